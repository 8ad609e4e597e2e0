"""Helpers that the study packages (:mod:`memjax.studies.reproduction`,
:mod:`~memjax.studies.stability`, :mod:`~memjax.studies.spectral`, ...) share, in one internal
namespace (as ``optimistix.internal`` does): atomic output files and progress reporting. Not
part of the API a user calls; the names may change without notice."""

from ._atomic import atomic_write as atomic_write
from ._atomic import write_json as write_json
from ._atomic import write_text as write_text
from ._progress import Phases as Phases
from ._progress import tqdm as tqdm
