"""Small example systems of the paper: the Figure 4 mem-inerter + mass + spring + damper, by
both methods, as a sweep member and as the ``memjax demo``."""

from ._demo import figure4_demo as figure4_demo
from ._figure4 import FIGURE4 as FIGURE4
from ._figure4 import FIGURE4_CLASSICAL as FIGURE4_CLASSICAL
from ._figure4 import FIGURE4_DEFAULTS as FIGURE4_DEFAULTS
from ._figure4 import figure4_args as figure4_args
from ._figure4 import figure4_batch as figure4_batch
from ._figure4 import figure4_member as figure4_member
from ._figure4 import figure4_response as figure4_response
