"""memjax: differentiable simulation of mechanical systems with memory elements.

The integrated Lagrangian method (Machines 2024, 12(3), 208): configuration variables are time
integrals of the physical coordinates and the Lagrangian is built from memory state functions.
Importing memjax enables float64 in JAX (``jax_enable_x64``): the method's accuracy claims are
float64 claims.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from . import elements as elements  # noqa: E402
from . import shimmy as shimmy  # noqa: E402
from . import sweep as sweep  # noqa: E402
from ._batch import simulate_batch as simulate_batch  # noqa: E402
from ._elementwise import elementwise_batch as elementwise_batch  # noqa: E402
from ._reduction import AbstractReduction as AbstractReduction  # noqa: E402
from ._reduction import Extrema as Extrema  # noqa: E402
from ._reduction import Mean as Mean  # noqa: E402
from ._selfadjoint import SelfAdjointReport as SelfAdjointReport  # noqa: E402
from ._selfadjoint import check_self_adjoint as check_self_adjoint  # noqa: E402
from ._simulate import Solution as Solution  # noqa: E402
from ._simulate import simulate as simulate  # noqa: E402
from ._status import status_messages as status_messages  # noqa: E402
from ._system import AbstractLagrangianSystem as AbstractLagrangianSystem  # noqa: E402
from ._system import ClassicalLagrangian as ClassicalLagrangian  # noqa: E402
from ._system import IntegratedLagrangian as IntegratedLagrangian  # noqa: E402
from ._system import State as State  # noqa: E402
from ._system import euler_lagrange_parts as euler_lagrange_parts  # noqa: E402
from ._unrolled import Unrolled as Unrolled  # noqa: E402

__version__ = "0.1.0"
