"""Systems and helpers shared by the tests (one definition each, as diffrax/test/helpers.py).

`import helpers` works from every test folder: the root conftest's folder is on ``sys.path``.
"""

import contextlib
import logging

import jax
import numpy as np

import memjax
from memjax.elements import FluidMemInerter

#: The Figure 4 system's mass [kg], spring [N/m] and damper [N·s/m] of the engine tests.
M, K, C = 10.0, 1000.0, 5.0
#: The Table 1 device.
FLUID = FluidMemInerter()


def fluid_system() -> memjax.IntegratedLagrangian:
    """The Figure 4 system (eq 43, damper eq 48) with the mem-inerter in ``args``, so that its
    geometry is a traced input (gradients, batches of devices), and its stroke constraint."""

    def lbar(t, zeta, zeta_dot, device):
        return (device.co_energy(zeta_dot[0]) + 0.5 * M * zeta_dot[0] ** 2
                - 0.5 * K * zeta[0] ** 2)

    def dbar(t, zeta, zeta_dot, device):
        return 0.5 * C * zeta_dot[0] ** 2

    return memjax.IntegratedLagrangian(
        lbar, 1, dissipation=dbar,
        constraints={"stroke |x| < w/2": lambda t, s, device: device.stroke_margin(s.x[0])})


def sort_eigenvalues(lam):
    """Eigenvalues in a fixed order (by imaginary part, then real part, each rounded to 1e-8 so
    that a round-off difference does not reorder them)."""
    lam = np.asarray(lam)
    return lam[np.lexsort((np.round(lam.real, 8), np.round(lam.imag, 8)))]


@contextlib.contextmanager
def compilations():
    """``with compilations() as compiled: ...``: the messages of the XLA compilations that JAX
    logs inside the block (``jax.log_compiles``), as a list."""
    compiled = []
    handler = logging.Handler()
    handler.emit = lambda record: compiled.append(record.getMessage())
    logger = logging.getLogger("jax")
    logger.addHandler(handler)
    try:
        with jax.log_compiles():
            yield compiled
    finally:
        logger.removeHandler(handler)
    compiled[:] = [m for m in compiled if "Compiling" in m]
