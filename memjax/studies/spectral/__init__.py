"""Random vibration of linearised memjax systems in the frequency domain.

- :func:`state_space` / :class:`StateSpace` / :func:`series`: ``(A, B, C, D)`` of a system
  linearised about an equilibrium, with named inputs and outputs, by ``jax.jacfwd``; series
  connection with a shaping filter.
- :func:`frequency_response`, :func:`output_psd`: ``H(iω)`` and output PSDs on a grid.
- :func:`solve_lyapunov`, :func:`horizon_gramians`: the Lyapunov equation by a direct method
  with an implicit derivative, and the covariance over a finite horizon from rest;
  :func:`horizon_doublings`, :func:`series_norm`, :func:`balance_scaling`: how many doublings
  it needs, in the balanced coordinates it works in.
- :func:`stationary_covariance`, :func:`horizon_covariance`, :class:`Covariance`,
  :class:`SpectralStatus`: exact second moments, with a status where no stationary response
  exists.

The shimmy model on the ISO 8608 road of eq 80 (its shaping filter, the exact Table 5, the
spectral sizing objective) is built on these in :mod:`memjax.paper.spectral`.
"""

from ._lyapunov import SERIES_BOUND as SERIES_BOUND
from ._lyapunov import balance_scaling as balance_scaling
from ._lyapunov import horizon_doublings as horizon_doublings
from ._lyapunov import horizon_gramians as horizon_gramians
from ._lyapunov import lyapunov_residual as lyapunov_residual
from ._lyapunov import series_norm as series_norm
from ._lyapunov import solve_lyapunov as solve_lyapunov
from ._response import STATUS_MESSAGES as STATUS_MESSAGES
from ._response import Covariance as Covariance
from ._response import SpectralStatus as SpectralStatus
from ._response import frequency_response as frequency_response
from ._response import horizon_covariance as horizon_covariance
from ._response import output_psd as output_psd
from ._response import stability_status as stability_status
from ._response import stationary_covariance as stationary_covariance
from ._statespace import StateSpace as StateSpace
from ._statespace import series as series
from ._statespace import state_space as state_space
