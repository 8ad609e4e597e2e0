"""The engine: systems defined by a Lagrangian, their equations of motion by autodiff, and
their integration (one run, or a batch in lockstep).

Everything here is public API, re-exported by :mod:`memjax`; the layers above it (elements,
models, studies, the command line) use only these names, and the validators of
:mod:`memjax.engine.internal`.
"""

from ._auxlayout import AuxLayout as AuxLayout
from ._batch import simulate_batch as simulate_batch
from ._elementwise import elementwise_batch as elementwise_batch
from ._reduction import AbstractReduction as AbstractReduction
from ._reduction import Each as Each
from ._reduction import Extrema as Extrema
from ._reduction import Mean as Mean
from ._reduction import masked_ptp as masked_ptp
from ._reduction import masked_rms as masked_rms
from ._selfadjoint import SelfAdjointReport as SelfAdjointReport
from ._selfadjoint import check_self_adjoint as check_self_adjoint
from ._simulate import simulate as simulate
from ._solution import Solution as Solution
from ._status import Status as Status
from ._status import status_messages as status_messages
from ._system import AbstractLagrangianSystem as AbstractLagrangianSystem
from ._system import ClassicalLagrangian as ClassicalLagrangian
from ._system import IntegratedLagrangian as IntegratedLagrangian
from ._system import State as State
from ._system import euler_lagrange_parts as euler_lagrange_parts
from ._unrolled import Unrolled as Unrolled
