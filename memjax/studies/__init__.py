"""General studies on top of the engine and the models: sweeps, sensitivities, mem-inerter
sizing, and in sub-packages linearisation and modes (:mod:`memjax.studies.stability`), random
vibration (:mod:`memjax.studies.spectral`) and identification
(:mod:`memjax.studies.identification`). The paper's studies of its shimmy model are built on
them in :mod:`memjax.paper`.

- :func:`run_sweep` evaluates a member function ``fn(member) -> {name: value}`` over a
  :class:`Grid` (cartesian product) or :class:`Cases` (a list), in fixed-size compiled,
  vmapped chunks, sharded over devices, resumable from an on-disk store, into an
  ``xarray.Dataset``; a :class:`ChunkStore` knows which sweep filled it and refuses another,
  and :func:`failure_summary` says how many members failed and why.
- :func:`gradient`, :func:`value_and_gradient` and :func:`normalized_sensitivities`
  differentiate ``fn(params, adjoint)`` in reverse or forward mode, at a point or over a sweep.
- :func:`size_meminerter` designs the fluid mem-inerter geometry with any optax optimiser under
  geometric bounds and a stroke margin; :func:`grid_search` is the coarse comparison.
"""

from ._failures import failure_summary as failure_summary
from ._sensitivity import gradient as gradient
from ._sensitivity import normalized_sensitivities as normalized_sensitivities
from ._sensitivity import value_and_gradient as value_and_gradient
from ._sizing import GridSearchResult as GridSearchResult
from ._sizing import SizingResult as SizingResult
from ._sizing import constraint_slacks as constraint_slacks
from ._sizing import grid_search as grid_search
from ._sizing import size_meminerter as size_meminerter
from ._sizing import sizing_mode as sizing_mode
from ._spec import AbstractSpec as AbstractSpec
from ._spec import Cases as Cases
from ._spec import Grid as Grid
from ._store import ChunkStore as ChunkStore
from ._store import DamagedChunk as DamagedChunk
from ._store import StoreBusy as StoreBusy
from ._store import StoreMismatch as StoreMismatch
from ._sweep import run_sweep as run_sweep
