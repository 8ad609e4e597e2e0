"""Helpers that the layers above the engine (elements, models, studies) share with it, in one
internal namespace (as ``optimistix.internal`` does): the validators that turn bad input into
one ``ValueError`` naming the parameter and its allowed range. Not part of the API a user calls;
the names may change without notice."""

from ._validation import as_float_array as as_float_array
from ._validation import as_float_arrays as as_float_arrays
from ._validation import check_finite as check_finite
from ._validation import check_in_range as check_in_range
from ._validation import check_nonnegative as check_nonnegative
from ._validation import check_positive as check_positive
from ._validation import is_concrete as is_concrete
