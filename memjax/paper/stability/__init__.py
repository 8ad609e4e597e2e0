"""The shimmy model's stability (paper Section 6.2), on the general tools of
:mod:`memjax.studies.stability`: the least-damped modes over speed and load, the critical
(Hopf) speed with its gradient, the limit cycle above it, and the parallel-damper variant.

- :func:`shimmy_linearization`, :func:`shimmy_modes`, :func:`steering_abscissa`,
  :func:`stability_map`: the shimmy model about straight running (:class:`StraightRoad`).
- :func:`critical_speed` (optimistix bisection, implicit gradient),
  :func:`critical_speed_brackets`.
- :func:`straight_running`, :func:`growth_and_frequency`, :func:`limit_cycle_amplitudes`
  (and :func:`compile_limit_cycle`, its program compiled before the speeds are known).
- :func:`fit_parallel_damper`, :func:`damped_reproduction`, :func:`damped_report`: the
  parallel-damper variant (``ShimmyParams.c_p``) fitted to Table 5, and Tables 4-5 with it,
  run by the reproduction's batched cases (:func:`memjax.paper.reproduction.run_method`).
- :func:`stability_report`, :func:`modal_tables`: everything of ``memjax stability`` as files.
"""

from ._critical import critical_speed as critical_speed
from ._critical import critical_speed_brackets as critical_speed_brackets
from ._damped import damped_report as damped_report
from ._damped import damped_reproduction as damped_reproduction
from ._damped import fit_parallel_damper as fit_parallel_damper
from ._damped import random_rms as random_rms
from ._damped import random_rms_seeds as random_rms_seeds
from ._limit_cycle import compile_limit_cycle as compile_limit_cycle
from ._limit_cycle import growth_and_frequency as growth_and_frequency
from ._limit_cycle import limit_cycle_amplitudes as limit_cycle_amplitudes
from ._limit_cycle import straight_running as straight_running
from ._report import modal_tables as modal_tables
from ._report import stability_report as stability_report
from ._shimmy import NEUTRAL as NEUTRAL
from ._shimmy import SHIMMY_LABELS as SHIMMY_LABELS
from ._shimmy import STEERING as STEERING
from ._shimmy import StabilityMap as StabilityMap
from ._shimmy import StraightRoad as StraightRoad
from ._shimmy import shimmy_linearization as shimmy_linearization
from ._shimmy import shimmy_modes as shimmy_modes
from ._shimmy import stability_map as stability_map
from ._shimmy import steering_abscissa as steering_abscissa
