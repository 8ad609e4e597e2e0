"""Random vibration of linearised memjax systems in the frequency domain.

- :func:`state_space` / :class:`StateSpace` / :func:`series`: ``(A, B, C, D)`` of a system
  linearised about an equilibrium, with named inputs and outputs, by ``jax.jacfwd``; series
  connection with a shaping filter.
- :func:`frequency_response`, :func:`output_psd`: ``H(iω)`` and output PSDs on a grid.
- :func:`solve_lyapunov`, :func:`horizon_gramians`: the Lyapunov equation by a direct method
  with an implicit derivative, and the covariance over a finite horizon from rest.
- :func:`stationary_covariance`, :func:`horizon_covariance`, :class:`Covariance`,
  :class:`SpectralStatus`: exact second moments, with a status where no stationary response
  exists.
- :func:`iso8608_filter`: the road of eq 80 as an exact shaping filter.
- :func:`shimmy_state_space`, :func:`shimmy_rms`, :func:`stroke_rms`: the shimmy model on
  that road; :func:`spectral_ride_objective`: a sizing objective on the exact RMS for
  :func:`memjax.studies.size_meminerter`.
- :func:`exact_table5`, :func:`parallel_damper_scan`, :func:`gap_split`, :func:`fit_table5`:
  the paper's Table 5 in exact linear form, and a fit of its unstated values;
  :func:`spectral_report`: all of ``memjax spectral`` as files.
"""

from ._design import CONDITIONS as CONDITIONS
from ._design import PEAK_FACTOR as PEAK_FACTOR
from ._design import spectral_ride_objective as spectral_ride_objective
from ._lyapunov import horizon_gramians as horizon_gramians
from ._lyapunov import lyapunov_residual as lyapunov_residual
from ._lyapunov import solve_lyapunov as solve_lyapunov
from ._report import spectral_report as spectral_report
from ._report import table5_markdown as table5_markdown
from ._response import STATUS_MESSAGES as STATUS_MESSAGES
from ._response import Covariance as Covariance
from ._response import SpectralStatus as SpectralStatus
from ._response import frequency_response as frequency_response
from ._response import horizon_covariance as horizon_covariance
from ._response import output_psd as output_psd
from ._response import stability_status as stability_status
from ._response import stationary_covariance as stationary_covariance
from ._road import ROAD_INPUTS as ROAD_INPUTS
from ._road import iso8608_filter as iso8608_filter
from ._road import road_filter_for as road_filter_for
from ._shimmy import OUTPUT_SETS as OUTPUT_SETS
from ._shimmy import RoadInput as RoadInput
from ._shimmy import shimmy_initial_state as shimmy_initial_state
from ._shimmy import shimmy_rms as shimmy_rms
from ._shimmy import shimmy_road_state_space as shimmy_road_state_space
from ._shimmy import shimmy_state_space as shimmy_state_space
from ._shimmy import stroke_rms as stroke_rms
from ._statespace import StateSpace as StateSpace
from ._statespace import series as series
from ._statespace import state_space as state_space
from ._table5 import FIT_START as FIT_START
from ._table5 import exact_table5 as exact_table5
from ._table5 import fit_table5 as fit_table5
from ._table5 import gap_split as gap_split
from ._table5 import parallel_damper_scan as parallel_damper_scan
