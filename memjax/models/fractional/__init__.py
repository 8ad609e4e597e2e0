"""Fractional-order variants of the paper's example systems (causal left-Caputo dampers).

- :func:`figure4_fractional_member`: the Figure 4 system with a fractional mem-damper.
- :func:`shimmy_fractional_member`: the shimmy model with fractional dampers in place of c4
  (:func:`shimmy_fractional_batch`: a batch of them in lockstep);
  :func:`shimmy_alpha_sensitivity`: the indicators' derivatives with respect to α.
"""

from ._figure4 import FIGURE4_FRACTIONAL_DEFAULTS as FIGURE4_FRACTIONAL_DEFAULTS
from ._figure4 import figure4_fractional_member as figure4_fractional_member
from ._figure4 import figure4_fractional_response as figure4_fractional_response
from ._figure4 import figure4_fractional_system as figure4_fractional_system
from ._shimmy import c4_deflections as c4_deflections
from ._shimmy import fractional_damper as fractional_damper
from ._shimmy import shimmy_alpha_sensitivity as shimmy_alpha_sensitivity
from ._shimmy import shimmy_fractional_batch as shimmy_fractional_batch
from ._shimmy import shimmy_fractional_initial_state as shimmy_fractional_initial_state
from ._shimmy import shimmy_fractional_member as shimmy_fractional_member
from ._shimmy import shimmy_fractional_system as shimmy_fractional_system
