"""The fast L1 scheme: the L1 scheme of :func:`memjax.elements.caputo_l1` with the history part
of the kernel taken from the sum of exponentials of a :class:`memjax.elements.CaputoKernel`
(Jiang, Zhang, Zhang and Zhang, Commun. Comput. Phys. 21 (2017) 650, "L1-SOE").

On each step the newest interval keeps its exact L1 coefficient; the older history
``∫_0^(t_{n−1}) k(t_n − s) ẋ(s) ds`` is ``Σ_j w_j e^(−r_j h_n) φ_j + w_0 φ_0`` with the
kernel's states ``φ_j`` advanced exactly over each interval for the piecewise-linear x of L1.
O(N · n_states) work instead of O(N²), and the same discretisation as L1 up to the kernel's
quadrature error, provided every step is much longer than ``1/max_rate`` (the rates above the
grid are then negligible at lags of one step or more).
"""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._caputo import CaputoKernel


def _advance(kernel, phi, phi0, dx, h):
    # Exact over one interval for a constant rate dx/h: φ ← e^(−rh) φ + (dx/h)(1 − e^(−rh))/r.
    decay = jnp.exp(-kernel.rates * h)
    return decay * phi + (dx / h) * (-jnp.expm1(-kernel.rates * h)) / kernel.rates, phi0 + dx


def _history(kernel, phi, phi0, h):
    return jnp.sum(kernel.weights * jnp.exp(-kernel.rates * h) * phi) + kernel.zero_weight * phi0


def _local(kernel, h):
    # Exact L1 coefficient of the newest interval: h^(−α)/Γ(2−α).
    return h ** (-kernel.alpha) / jnp.exp(jax.lax.lgamma(2.0 - kernel.alpha))


@jax.jit
def caputo_l1_fast(values: Float[ArrayLike, " N"], times: Float[ArrayLike, " N"],
                   kernel: CaputoKernel) -> Float[Array, " N"]:
    """Left Caputo derivative ``ᶜD^α x`` (eq 15, t_A = times[0]) of samples, by the fast L1
    scheme, with α of `kernel`.

    **Arguments:**

    - `values`, `times`: as :func:`memjax.elements.caputo_l1`.
    - `kernel`: the :class:`CaputoKernel` (α and the rate grid; steps ≫ 1/max_rate).

    **Returns:**

    ``ᶜD^α x(t_j)``, shape ``(N,)``, 0 at ``t_0``.
    """
    x, t = jnp.asarray(values, float), jnp.asarray(times, float)
    dx, h = x[1:] - x[:-1], t[1:] - t[:-1]
    phi = jnp.zeros(kernel.rates.shape[-1])

    def step(carry, inputs):
        phi, phi0 = carry
        dx_n, h_n = inputs
        d = _history(kernel, phi, phi0, h_n) + _local(kernel, h_n) * dx_n
        return _advance(kernel, phi, phi0, dx_n, h_n), d

    _, d = jax.lax.scan(step, (phi, jnp.zeros(())), (dx, h))
    return jnp.concatenate([jnp.zeros(1), d])


@jax.jit
def l1_fast_relaxation(kernel: CaputoKernel, lam: Float[ArrayLike, ""],
                       times: Float[ArrayLike, " N"], y0: Float[ArrayLike, ""] = 1.0
                       ) -> Float[Array, " N"]:
    """Solve ``ᶜD^α y = −λ y``, ``y(0) = y0`` by the implicit fast L1 scheme (as
    :func:`memjax.elements.l1_relaxation`, with the history from the kernel's states).
    O(N · n_states) work; differentiable in α, λ, y0.

    **Arguments:**

    - `kernel`: the :class:`CaputoKernel`; `lam`: λ; `times`: the mesh from 0; `y0`: y(0).

    **Returns:**

    ``y(t_j)``, shape ``(N,)``.
    """
    t = jnp.asarray(times, float)
    lam = jnp.asarray(lam, float)
    y0 = jnp.asarray(y0, float)

    def step(carry, h_n):
        y, phi, phi0 = carry
        c = _local(kernel, h_n)
        y_new = (c * y - _history(kernel, phi, phi0, h_n)) / (c + lam)
        phi, phi0 = _advance(kernel, phi, phi0, y_new - y, h_n)
        return (y_new, phi, phi0), y_new

    carry = (y0, jnp.zeros(kernel.rates.shape[-1]), jnp.zeros(()))
    _, ys = jax.lax.scan(step, carry, t[1:] - t[:-1])
    return jnp.concatenate([y0[None], ys])
