"""Stability of memjax systems: linearisation about an equilibrium and modal analysis.

- :func:`linearize` / :func:`find_equilibrium` / :class:`Linearization`: ``A = ∂f/∂z`` of the
  first-order vector field in the physical state ``(x, v, aux)`` by ``jax.jacfwd``, with the
  structurally zero eigenvalues (coordinates without restoring force) removable and explained.
- :func:`modal_analysis` / :class:`Modes` / :func:`mode_table`: eigenvalues, frequencies,
  damping ratios, mode shapes labelled by the coordinates; :func:`family_abscissa`, the
  spectral abscissa of a family of modes.

The shimmy model's stability study (paper Section 6.2: least-damped modes over speed and load,
the critical speed, limit cycles, the parallel-damper variant) is built on these in
:mod:`memjax.paper.stability`.
"""

from ._linearize import Linearization as Linearization
from ._linearize import find_equilibrium as find_equilibrium
from ._linearize import linearize as linearize
from ._linearize import vector_field as vector_field
from ._modal import Modes as Modes
from ._modal import family_abscissa as family_abscissa
from ._modal import modal_analysis as modal_analysis
from ._modal import mode_table as mode_table
from ._modal import table_csv as table_csv
from ._modal import table_markdown as table_markdown
