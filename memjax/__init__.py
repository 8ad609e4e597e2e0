"""memjax: differentiable simulation of mechanical systems with memory elements.

The integrated Lagrangian method (Machines 2024, 12(3), 208): configuration variables are time
integrals of the physical coordinates and the Lagrangian is built from memory state functions.

The layers, each using only the public names of those below it:

- :mod:`memjax.engine` (re-exported here): systems, their equations of motion by autodiff,
  :func:`simulate`, :func:`simulate_batch`, reductions, status codes;
- :mod:`memjax.elements`: mem-inerters, mem-springs, mem-dampers (paper Section 2, 5.1);
- :mod:`memjax.models`: the paper's Figure 4 system (:mod:`memjax.models.examples`) and the
  9-DOF vehicle shimmy model of Section 6 (:mod:`memjax.models.shimmy`);
- :mod:`memjax.studies`: the general study tools: sweeps, sensitivities, mem-inerter sizing,
  linearisation and modes, random vibration, identification;
- :mod:`memjax.paper`: the paper's studies of the shimmy model on those tools: the
  reproduction of Tables 4-5, the stability study, the exact random-road Table 5;
- :mod:`memjax.cli`: the ``memjax`` command.

``import memjax`` loads the engine and the elements; ``memjax.models``, ``memjax.studies`` and
``memjax.paper`` load on first use (the studies bring xarray, optax and tqdm).

Importing memjax changes global settings of JAX, loudly documented here because they are
global:

- it enables float64 (``jax_enable_x64``): the method's accuracy claims are float64 claims;
- on a CPU, unless you set ``XLA_FLAGS`` with ``--xla_force_host_platform_device_count``
  yourself (or set ``MEMJAX_CPU_LAYOUT=off``), it adds to ``XLA_FLAGS`` one single-threaded
  XLA CPU device per core, the layout in which batches and sweeps run on every core
  (:func:`memjax._devices.default_cpu_layout`; docs/performance.md). It takes effect only if
  JAX's backend has not started yet, so import memjax before your first JAX computation;
- it adds to ``XLA_FLAGS`` the XLA CPU workarounds of :data:`memjax._devices.WORKAROUNDS`
  (today one: XLA's concurrency-optimised scheduler off, under which some programs waited
  forever), each unless your ``XLA_FLAGS`` set that flag, none with
  ``MEMJAX_XLA_WORKAROUNDS=off``.
"""

import importlib as _importlib

from ._devices import default_cpu_layout as _default_cpu_layout
from ._devices import xla_workarounds as _xla_workarounds

_default_cpu_layout()
_xla_workarounds()

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from . import elements as elements  # noqa: E402
from .engine import AbstractLagrangianSystem as AbstractLagrangianSystem  # noqa: E402
from .engine import AbstractReduction as AbstractReduction  # noqa: E402
from .engine import AuxLayout as AuxLayout  # noqa: E402
from .engine import ClassicalLagrangian as ClassicalLagrangian  # noqa: E402
from .engine import Each as Each  # noqa: E402
from .engine import Extrema as Extrema  # noqa: E402
from .engine import IntegratedLagrangian as IntegratedLagrangian  # noqa: E402
from .engine import Mean as Mean  # noqa: E402
from .engine import SelfAdjointReport as SelfAdjointReport  # noqa: E402
from .engine import Solution as Solution  # noqa: E402
from .engine import State as State  # noqa: E402
from .engine import Status as Status  # noqa: E402
from .engine import Unrolled as Unrolled  # noqa: E402
from .engine import check_self_adjoint as check_self_adjoint  # noqa: E402
from .engine import elementwise_batch as elementwise_batch  # noqa: E402
from .engine import euler_lagrange_parts as euler_lagrange_parts  # noqa: E402
from .engine import masked_ptp as masked_ptp  # noqa: E402
from .engine import masked_rms as masked_rms  # noqa: E402
from .engine import simulate as simulate  # noqa: E402
from .engine import simulate_batch as simulate_batch  # noqa: E402
from .engine import status_messages as status_messages  # noqa: E402

__version__ = "0.3.0"

_LAZY = ("models", "studies", "paper", "cli")


def __getattr__(name):
    if name in _LAZY:
        return _importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + list(_LAZY))
