"""Helpers that the study packages (:mod:`memjax.studies`, the paper's studies in
:mod:`memjax.paper`) share, in one internal namespace (as ``optimistix.internal`` does): atomic
output files, progress reporting and the choice of differentiation mode, also used by the
command line. Not
part of the API a user calls; the names may change without notice."""

from ._atomic import atomic_write as atomic_write
from ._atomic import save_figure as save_figure
from ._atomic import write_json as write_json
from ._atomic import write_text as write_text
from ._progress import Phases as Phases
from ._progress import tqdm as tqdm
from ._sensitivity import AUTO_FORWARD_MAX as AUTO_FORWARD_MAX
from ._sensitivity import adjoint_for as adjoint_for
from ._sensitivity import resolve_mode as resolve_mode
