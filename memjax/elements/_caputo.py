"""The left Caputo derivative of paper eq 15 (order 0 < α < 1, lower terminal t_A = 0), two ways.

- The L1 scheme (:func:`caputo_l1`, :func:`l1_relaxation`): the exact history, O(N²) in the
  number of samples N, with a known order of accuracy; the reference.
- The diffusive (sum-of-exponentials) representation (:class:`CaputoKernel`): the power-law
  kernel ``t^(-α)/Γ(1−α)`` of eq 15 written as an integral of decaying exponentials,
  discretised on a geometric grid of rates. The history is then carried by a few dozen
  first-order states that a diffrax solver integrates like any other state
  (:func:`kernel_relaxation` for the scalar test equation; the fractional elements in a
  model). The same kernel also gives the fast L1 scheme of memjax/elements/_fast_l1.py.

For 0 < α < 1 (n = 1 in eq 15) the left Caputo derivative of a signal ``x`` is the fractional
integral of order ``1 − α`` of its rate, ``ᶜD^α x = I^(1−α) ẋ`` with
``I^β u (t) = ∫_0^t (t − s)^(β−1) u(s) ds / Γ(β)``.
"""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array, is_concrete


def check_order(owner: str, alpha: ArrayLike) -> None:
    """Raise `ValueError` unless every entry of the concrete `alpha` lies in (0, 1]."""
    if not is_concrete(alpha):
        return
    a = np.asarray(alpha)
    if not np.all(np.isfinite(a) & (a > 0.0) & (a <= 1.0)):
        raise ValueError(f"{owner}: alpha must lie in (0, 1] (got alpha={a})")


def graded_mesh(t1: float, n: int, alpha: float) -> np.ndarray:
    """The graded mesh ``t_j = t1 (j/n)^r`` with ``r = (2 − α)/α`` on which the L1 scheme keeps
    its order ``2 − α`` for solutions that behave like ``t^α`` near ``t = 0`` (Stynes,
    O'Riordan and Gracia, SIAM J. Numer. Anal. 55 (2017) 1057), such as the Mittag-Leffler
    function. On a uniform mesh such a solution limits the order to α.

    **Arguments:**

    - `t1`: end time; `n`: number of intervals; `alpha`: the order (0 < α < 1).

    **Returns:**

    The ``n + 1`` mesh points, a NumPy array (the mesh is data, not a traced value).
    """
    return float(t1) * (np.arange(n + 1) / n) ** ((2.0 - alpha) / alpha)


def _l1_coefficients(times, m, alpha):
    """Coefficients ``c_k`` (k = 1..N, zero for k > m) of the L1 sum
    ``ᶜD^α x(t_m) ≈ Σ_k c_k (x_k − x_{k−1})``, where on interval k the rate of x is taken as the
    constant ``(x_k − x_{k−1})/(t_k − t_{k−1})`` and integrated against the kernel exactly:
    ``c_k = ((t_m − t_{k−1})^(1−α) − (t_m − t_k)^(1−α)) / (Γ(2−α) (t_k − t_{k−1}))``."""
    tm = times[m]
    active = jnp.arange(1, times.shape[0]) <= m
    upper = jnp.where(active, tm - times[:-1], 1.0)
    lower = jnp.where(active, jnp.maximum(tm - times[1:], 0.0), 0.0)
    width = jnp.where(active, times[1:] - times[:-1], 1.0)
    # a^(1−α) − b^(1−α) = −a^(1−α) expm1((1−α) log1p(−(a−b)/a)) with a − b the interval width:
    # no cancellation when b is close to a (an interval far back in the history, or the tiny
    # first intervals of a graded mesh), which the plain difference and log(b/a) suffer from.
    inner = lower > 0.0
    frac = jnp.where(inner, width / upper, 0.0)
    diff = jnp.where(inner, -(upper ** (1 - alpha)) * jnp.expm1((1 - alpha) * jnp.log1p(-frac)),
                     upper ** (1 - alpha))
    return jnp.where(active, diff / (width * jnp.exp(jax.lax.lgamma(2.0 - alpha))), 0.0)


@jax.jit
def caputo_l1(values: Float[ArrayLike, " N"], times: Float[ArrayLike, " N"],
              alpha: Float[ArrayLike, ""]) -> Float[Array, " N"]:
    """Left Caputo derivative ``ᶜD^α x`` (paper eq 15, 0 < α < 1, t_A = times[0]) of samples of
    a signal, by the L1 scheme: x piecewise linear between the samples, the kernel integrated
    exactly. Error O(h^(2−α)) for a twice continuously differentiable x on a uniform mesh
    (Lin and Xu, J. Comput. Phys. 225 (2007) 1533); O(N²) work, O(N) memory.

    **Arguments:**

    - `values`: ``x(t_j)``, shape ``(N,)``.
    - `times`: increasing ``t_j`` (any mesh), shape ``(N,)``.
    - `alpha`: the order.

    **Returns:**

    ``ᶜD^α x(t_j)``, shape ``(N,)``; the entry at ``t_0`` is 0 (the integral over an empty
    history).
    """
    x = jnp.asarray(values, float)
    t = jnp.asarray(times, float) - jnp.asarray(times, float)[0]
    alpha = jnp.asarray(alpha, float)
    dx = x[1:] - x[:-1]
    return jax.lax.map(lambda m: jnp.sum(_l1_coefficients(t, m, alpha) * dx),
                       jnp.arange(x.shape[0]))


@jax.jit
def l1_relaxation(alpha: Float[ArrayLike, ""], lam: Float[ArrayLike, ""],
                  times: Float[ArrayLike, " N"], y0: Float[ArrayLike, ""] = 1.0
                  ) -> Float[Array, " N"]:
    """Solve the fractional relaxation equation ``ᶜD^α y = −λ y``, ``y(0) = y0`` (exact solution
    ``y0 E_α(−λ t^α)``, the Mittag-Leffler function) by the implicit L1 scheme: at each mesh
    point the L1 sum of :func:`caputo_l1` over the whole history, with the newest value
    unknown, is set equal to ``−λ y_m`` and solved for ``y_m``. O(N²) work.

    On :func:`graded_mesh` the error is O(N^−(2−α)) in the maximum norm.

    **Arguments:**

    - `alpha`: the order, 0 < α < 1.
    - `lam`: the rate λ > 0 [s^−α].
    - `times`: the mesh, starting at 0, shape ``(N,)``.
    - `y0`: the initial value.

    **Returns:**

    ``y(t_j)``, shape ``(N,)``.
    """
    t = jnp.asarray(times, float)
    alpha, lam = jnp.asarray(alpha, float), jnp.asarray(lam, float)
    n = t.shape[0]
    y = jnp.zeros(n).at[0].set(y0)

    def step(m, y):
        c = _l1_coefficients(t, m, alpha)
        dy = jnp.where(jnp.arange(1, n) < m, y[1:] - y[:-1], 0.0)  # the known history
        newest = c[m - 1]
        return y.at[m].set((newest * y[m - 1] - jnp.sum(c * dy)) / (newest + lam))

    return jax.lax.fori_loop(1, n, step, y)


#: Default rate grid of :class:`CaputoKernel` [1/s]: rates from 1e-5 to 1e6, 2 per e-fold
#: (51 exponentials plus one integrator state): chosen so that the relaxation test
#: ``ᶜD^α y = −y`` meets 1e-4 relative on [0, 10] for α = 0.3 ... 0.9 (the accuracy found is
#: in docs/fractional.md). Rates up to 1e6 need an implicit solver or steps below about 2e-6 s.
MIN_RATE, MAX_RATE, SPACING = 1e-5, 1e6, 0.5


class CaputoKernel(eqx.Module):
    """The kernel ``t^(−α)/Γ(1−α)`` of the left Caputo derivative (paper eq 15, 0 < α ≤ 1) as a
    sum of exponentials: its diffusive representation

        t^(−α)/Γ(1−α) = (sin απ / π) ∫_0^∞ r^(α−1) e^(−r t) dr

    on the geometric grid ``r_j = min_rate · e^(j h)`` up to ``max_rate``, by the trapezoidal rule
    in ``log r`` (exponentially convergent in h for this analytic integrand). The rates outside
    the grid are kept, not dropped: those below it (``r t ≪ 1`` over the horizon) act as one
    plain integrator (a rate-0 state), those above it (``r ≫`` any frequency of the signal) as
    an instantaneous term, ``e^(−r t) ≈ δ(t)/r``. So

        I^(1−α) u (t) ≈ Σ_j w_j φ_j(t) + w_0 φ_0(t) + w_∞ u(t),
        φ̇_j = −r_j φ_j + u,   φ̇_0 = u,   φ_j(0) = φ_0(0) = 0,

    and ``ᶜD^α x = I^(1−α) ẋ``. The states start at zero: the history begins at t = 0, the
    lower terminal t_A of eq 15. At α = 1 every weight but ``w_∞ = 1`` vanishes (``I^0 u = u``):
    the integer-order limit is exact.

    The weights are JAX functions of α (differentiable); the rates depend only on the grid.

    **Arguments:**

    - `alpha`: the order, 0 < α ≤ 1 (an array: traced, vmappable, differentiable).
    - `min_rate`, `max_rate` [1/s]: the grid (Python floats; they fix the number of states).
      `max_rate` sets the stiffness: an explicit solver needs steps below about
      ``2/max_rate``; frequencies well below `max_rate` are represented accurately.
    - `spacing`: grid step h in ``log r``.
    """

    alpha: Float[Array, "*batch"]
    rates: Float[Array, " n"]
    spacing: float = eqx.field(static=True)

    def __init__(self, alpha: ArrayLike, *, min_rate: float = MIN_RATE,
                 max_rate: float = MAX_RATE, spacing: float = SPACING):
        if not (0.0 < min_rate < max_rate and math.isfinite(max_rate)):
            raise ValueError("CaputoKernel: need 0 < min_rate < max_rate < inf "
                             f"(got min_rate={min_rate}, max_rate={max_rate})")
        if not spacing > 0.0:
            raise ValueError(f"CaputoKernel: spacing must be > 0 (got {spacing})")
        check_order("CaputoKernel", alpha)
        self.alpha = as_float_array(alpha)
        n = int(math.floor(math.log(max_rate / min_rate) / spacing + 1e-9)) + 1
        self.rates = jnp.asarray(min_rate * np.exp(spacing * np.arange(n)))
        self.spacing = float(spacing)

    @property
    def n_states(self) -> int:
        """Number of auxiliary states: one per rate, plus the integrator."""
        return self.rates.shape[-1] + 1

    def _density(self):
        # sin(απ)/π written as sin((1−α)π)/π: exactly 0 at α = 1.
        return jnp.sin(jnp.pi * (1.0 - self.alpha)) / jnp.pi

    @property
    def weights(self) -> Float[Array, "*batch n"]:
        """``w_j = (sin απ/π) r_j^α h`` (trapezoidal rule in log r of the density r^(α−1))."""
        a = self.alpha[..., None]
        return (jnp.sin(jnp.pi * (1.0 - a)) / jnp.pi) * self.rates**a * self.spacing

    @property
    def zero_weight(self) -> Float[Array, "*batch"]:
        """``w_0 = (sin απ/π) r_lo^α/α``: the rates below ``r_lo = min_rate e^(−h/2)``."""
        r_lo = self.rates[0] * math.exp(-0.5 * self.spacing)
        return self._density() * r_lo**self.alpha / self.alpha

    @property
    def tail_weight(self) -> Float[Array, "*batch"]:
        """``w_∞ = (sin απ/π) r_hi^(α−1)/(1−α) = sinc(1−α) r_hi^(α−1)``: the rates above
        ``r_hi = max_rate e^(h/2)``, each contributing ``u/r``; 1 at α = 1."""
        r_hi = self.rates[-1] * math.exp(0.5 * self.spacing)
        return jnp.sinc(1.0 - self.alpha) * r_hi ** (self.alpha - 1.0)

    def mode_rates(self, states: Float[ArrayLike, "*shape m"],
                   u: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape m"]:
        """Rates of the states: ``φ̇_j = −r_j φ_j + u``, ``φ̇_0 = u``.

        **Arguments:**

        - `states`: ``(φ_1 ... φ_n, φ_0)``, trailing axis :attr:`n_states`.
        - `u`: the input signal at the same instant.

        **Returns:**

        The rates, with the shape of `states`.
        """
        states, u = jnp.asarray(states), jnp.asarray(u)[..., None]
        return jnp.concatenate([-self.rates * states[..., :-1] + u, u], axis=-1)

    def integral(self, states: Float[ArrayLike, "*shape m"],
                 u: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``I^(1−α) u`` from the states and the present input; with ``u = ẋ`` this is the
        Caputo derivative ``ᶜD^α x`` (eq 15); with ``u = x`` (and ``ζ = ∫_0 x``) it is
        ``ᶜD^α ζ``, the argument of eq 50.

        **Arguments:**

        - `states`: as in :meth:`mode_rates`.
        - `u`: the input at the same instant.

        **Returns:**

        ``Σ w_j φ_j + w_0 φ_0 + w_∞ u``.
        """
        states, u = jnp.asarray(states), jnp.asarray(u)
        return (jnp.sum(self.weights * states[..., :-1], axis=-1)
                + self.zero_weight * states[..., -1] + self.tail_weight * u)

    def integral_rate(self, states: Float[ArrayLike, "*shape m"], u: Float[ArrayLike, "*shape"],
                      u_dot: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Time derivative of :meth:`integral`: ``d/dt I^(1−α) u``, which is the Caputo
        derivative ``ᶜD^α u`` when ``u(0) = 0``.

        **Arguments:**

        - `states`, `u`: as in :meth:`integral`; `u_dot`: the rate of the input.

        **Returns:**

        ``Σ w_j (u − r_j φ_j) + w_0 u + w_∞ u̇``.
        """
        states, u, u_dot = jnp.asarray(states), jnp.asarray(u), jnp.asarray(u_dot)
        return (jnp.sum(self.weights * (u[..., None] - self.rates * states[..., :-1]), axis=-1)
                + self.zero_weight * u + self.tail_weight * u_dot)


def kernel_relaxation(kernel: CaputoKernel, lam: Float[ArrayLike, ""],
                      times: Float[ArrayLike, " T"], y0: Float[ArrayLike, ""] = 1.0, *,
                      solver=None, rtol: float = 1e-10, atol: float = 1e-12,
                      max_steps: int = 100_000) -> Float[Array, " T"]:
    """Solve ``ᶜD^α y = −λ y``, ``y(0) = y0`` with the sum-of-exponentials kernel, as an ODE for
    ``(y, φ)`` integrated by diffrax: :meth:`CaputoKernel.integral` of ``u = ẏ`` equals ``−λ y``,
    so ``ẏ = −(λ y + Σ w_j φ_j + w_0 φ_0)/w_∞`` and the states follow
    :meth:`CaputoKernel.mode_rates`. Differentiable in α, λ and y0.

    **Arguments:**

    - `kernel`: the :class:`CaputoKernel` (its α and rate grid).
    - `lam`: λ; `times`: save times (starting at 0); `y0`: initial value.
    - `solver`: a diffrax solver (default ``Kvaerno5()``: the fastest rates are stiff).
    - `rtol`, `atol`: tolerances of the adaptive step.
    - `max_steps`: step limit of an adaptive run.

    **Returns:**

    ``y`` at `times`.
    """
    import diffrax

    times = jnp.asarray(times, float)
    lam = jnp.asarray(lam, float)

    def rhs(t, state, args):
        y, phi = state
        y_dot = -(lam * y + kernel.integral(phi, 0.0)) / kernel.tail_weight
        return y_dot, kernel.mode_rates(phi, y_dot)

    t0, t1 = times[0], times[-1]
    # Adaptive only: equal Kvaerno5 steps with a chord root finder reported a diverged
    # nonlinear solve at 10⁴ steps on [0, 10]; for equal steps use l1_fast_relaxation.
    controller = diffrax.PIDController(rtol=rtol, atol=atol)
    solver = diffrax.Kvaerno5() if solver is None else solver
    state0 = (jnp.asarray(y0, float), jnp.zeros(kernel.n_states))
    sol = diffrax.diffeqsolve(diffrax.ODETerm(rhs), solver, t0, t1, 1e-8, state0,
                              saveat=diffrax.SaveAt(ts=times), stepsize_controller=controller,
                              max_steps=max_steps)
    return sol.ys[0]
