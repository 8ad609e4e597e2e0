"""Road excitation of the shimmy model: the pulse of eq 79 and the random road of eq 80.

A road gives, for both front wheels, the height ``q(t)`` (used by the classical method and the
tire loads, eqs 70-71, 76) and its exact time integral ``ξ(t) = ∫₀ᵗ q dτ`` (eq 62), which enters
the integrated potential V̄ (eq 64). Both come from one representation, so the two methods see
the same road. Roads are ``eqx.Module`` pytrees passed in ``args``: a new road (another seed,
speed or class) is new data, not a new program, and ``jax.grad``/``jax.vmap`` pass through it.
"""

from __future__ import annotations

import abc
import functools

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, PRNGKeyArray

from ...engine.internal import as_float_array, check_positive, is_concrete

#: ISO 8608 (and GB/T 7031) geometric-mean displacement PSD ``G_q(n0)`` at n0 = 0.1 m⁻¹ of the
#: road classes A-H [m³]: 16·4^k × 10⁻⁶.
ISO8608_GQ = {c: 16e-6 * 4.0**k for k, c in enumerate("ABCDEFGH")}


def iso8608_psd(n: Float[ArrayLike, "*s"], road_class: str = "B", n0: float = 0.1) -> Float[
        Array, "*s"]:
    """Target one-sided spatial PSD ``G_q(n) = G_q(n0) (n/n0)⁻²`` of ISO 8608 [m³].

    **Arguments:**

    - `n`: spatial frequency [1/m].
    - `road_class`: ``"A"`` ... ``"H"``.
    - `n0`: reference spatial frequency [1/m].

    **Returns:**

    ``G_q(n)``, with the shape of `n`.
    """
    return road_class_gq(road_class) * (as_float_array(n) / n0) ** -2


def stationary_variance(gq, n0, n00) -> Float[Array, ""]:
    """Variance ``π n0² G_q(n0) / (2 n00)`` [m²] of the stationary road of eq 80.

    It follows from ``q̇ = −2π f0 q + b w`` with ``f0 = n00 v``, ``b = 2π n0 √(G_q v/2)`` and unit
    white noise (see :func:`random_road`): ``b²/(2·2π f0)``. It does not depend on the speed,
    as a property of the road itself must not.
    """
    return jnp.pi * n0**2 * gq / (2.0 * n00)


def road_class_gq(road_class) -> Float[Array, ""]:
    """``G_q(n0)`` [m³] of an ISO 8608 road class, given as its letter ``"A"`` ... ``"H"``
    (:data:`ISO8608_GQ`) or as its index ``k`` (0 = A, 1 = B, ... 7 = H; ``16e-6 · 4^k``, a
    number that may be traced and vmapped, also fractional). Every function of the shimmy model
    that takes a road class takes either spelling."""
    if isinstance(road_class, str):
        if road_class not in ISO8608_GQ:
            raise ValueError(f"road_class must be one of {', '.join(ISO8608_GQ)} or a class "
                             f"index 0-7 (got {road_class!r})")
        return as_float_array(ISO8608_GQ[road_class])
    k = jnp.asarray(road_class, dtype=jnp.result_type(float))
    if is_concrete(k) and not np.all((np.asarray(k) >= 0) & (np.asarray(k) <= 7)):
        raise ValueError(f"road_class index must be in [0, 7] (0 = A ... 7 = H; got "
                         f"{np.asarray(k).tolist()!r})")
    return ISO8608_GQ["A"] * 4.0**k


class AbstractRoad(eqx.Module):
    """Road under the left and right front wheels as a function of time.

    **Fields:**

    - `speed`: the vehicle speed v [m/s] the road was built for (it must equal the
      `ShimmyParams.v` of the run: the speed turns distance into time).
    """

    speed: eqx.AbstractVar[Float[Array, ""]]

    @abc.abstractmethod
    def profile(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        """Road heights ``(q_1, q_2)`` [m] under the left and right wheel at time t."""

    @abc.abstractmethod
    def integral(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        """Exact integrals ``(ξ_1, ξ_2) = ∫₀ᵗ q dτ`` [m·s] (eq 62)."""

    @property
    @abc.abstractmethod
    def duration(self) -> float:
        """Time span over which the road is defined [s] (``inf`` if unbounded)."""


class PulseRoad(AbstractRoad):
    """The bump of eq 79: ``q(t) = (A/2)(1 − cos(2π v t/l))`` for ``0 ≤ t ≤ l/v``, zero before
    and after, on each wheel (scaled by `gains`, delayed by `delay`).

    Its integral is exact: ``ξ(t) = (A/2)(τ − sin(ω τ)/ω)`` with ``ω = 2π v/l`` and
    ``τ = clip(t − delay, 0, l/v)``. ``q`` is C¹ (its second derivative jumps at both ends of
    the pulse), so an adaptive solver handles it with a few extra steps.

    **Fields:**

    - `amplitude`: A [m], > 0 (0.08 m in the paper).
    - `length`: l [m], > 0 (not stated in the paper; see `ShimmyParams.pulse_length`).
    - `speed`: v [m/s], > 0.
    - `delay`: time at which the pulse starts [s], >= 0. Default 0.
    - `gains`: ``(left, right)`` factors on the pulse. Default ``(1, 1)``: both wheels meet the
      same bump at the same time.
    """

    amplitude: Float[Array, ""] = eqx.field(converter=as_float_array)
    length: Float[Array, ""] = eqx.field(converter=as_float_array)
    speed: Float[Array, ""] = eqx.field(converter=as_float_array)
    delay: Float[Array, ""] = eqx.field(converter=as_float_array, default=0.0)
    gains: Float[Array, 2] = eqx.field(converter=as_float_array, default=(1.0, 1.0))

    def __check_init__(self):
        for name in ("amplitude", "length", "speed"):
            check_positive("PulseRoad", name, getattr(self, name))
        if is_concrete(self.delay) and not float(self.delay) >= 0:
            raise ValueError(f"PulseRoad: delay must be >= 0 (got delay={float(self.delay)})")
        if self.gains.shape != (2,):
            raise ValueError(f"PulseRoad: gains must have shape (2,) (got {self.gains.shape})")

    @property
    def pulse_time(self) -> Float[Array, ""]:
        """l/v: how long the wheel is on the bump [s]."""
        return self.length / self.speed

    @property
    def duration(self) -> float:
        return float("inf")

    def _tau(self, t):
        return jnp.clip(as_float_array(t) - self.delay, 0.0, self.pulse_time)

    def profile(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        omega = 2.0 * jnp.pi * self.speed / self.length
        # cos(ω τ) = 1 at both clipped ends, so q is 0 outside the pulse without a branch.
        return self.gains * (0.5 * self.amplitude * (1.0 - jnp.cos(omega * self._tau(t))))

    def integral(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        omega = 2.0 * jnp.pi * self.speed / self.length
        tau = self._tau(t)
        return self.gains * (0.5 * self.amplitude * (tau - jnp.sin(omega * tau) / omega))


def pulse_road(params, **overrides) -> PulseRoad:
    """The pulse of eq 79 for a :class:`~memjax.models.shimmy.ShimmyParams`:
    ``A = pulse_amplitude``, ``l = pulse_length``, ``v = params.v``; `overrides` go to
    :class:`PulseRoad`."""
    kwargs = dict(amplitude=params.pulse_amplitude, length=params.pulse_length, speed=params.v)
    kwargs.update(overrides)
    return PulseRoad(**kwargs)


class RandomRoad(AbstractRoad):
    """A sampled random road: heights on a uniform time grid ``t_k = k·dt``, interpolated
    piecewise linearly, with the exact (piecewise quadratic) integral of the interpolant.

    On ``[t_k, t_k+1]`` with ``τ = (t − t_k)/dt``: ``q = q_k + (q_k+1 − q_k) τ`` and
    ``ξ = Ξ_k + dt (q_k τ + (q_k+1 − q_k) τ²/2)``, where ``Ξ_k`` is the trapezoidal sum of the
    heights (exact for the interpolant). Outside the grid the height is held at its end value
    and ξ continues linearly, so both stay continuous. Build one with :func:`random_road`.

    Integrate over it with a constant step that divides `dt`
    (:func:`~memjax.models.shimmy.simulate_shimmy` does), so that no step straddles a kink of the
    interpolant: there the vector field is a polynomial in t, and the solver keeps its order.
    An adaptive solver would instead reject steps at every kink.

    **Fields:**

    - `dt`: grid spacing [s] (static, like the number of grid points: a road of another
      spacing is another program).
    - `heights`: ``(2, N)`` heights ``q_k`` of the left and right track [m].
    - `integrals`: ``(2, N)`` node values ``Ξ_k = ∫₀^{t_k} q`` [m·s].
    - `speed`: vehicle speed v [m/s].
    """

    dt: float = eqx.field(static=True)
    heights: Float[Array, "2 N"]
    integrals: Float[Array, "2 N"]
    speed: Float[Array, ""]

    @property
    def duration(self) -> float:
        return self.dt * (self.heights.shape[-1] - 1)

    @property
    def times(self) -> Float[Array, " N"]:
        """The grid times ``t_k = k·dt`` [s]."""
        return self.dt * jnp.arange(self.heights.shape[-1])

    def _locate(self, t):
        n = self.heights.shape[-1]
        s = jnp.clip(as_float_array(t) / self.dt, 0.0, n - 1.0)
        k = jnp.clip(jnp.floor(s), 0, n - 2).astype(jnp.int32)
        return k, s - k

    def profile(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        k, tau = self._locate(t)
        q0, q1 = self.heights[:, k], self.heights[:, k + 1]
        return q0 + (q1 - q0) * tau

    def integral(self, t: Float[ArrayLike, ""]) -> Float[Array, 2]:
        k, tau = self._locate(t)
        q0, q1 = self.heights[:, k], self.heights[:, k + 1]
        t = as_float_array(t)
        inside = self.integrals[:, k] + self.dt * tau * (q0 + 0.5 * (q1 - q0) * tau)
        end = self.dt * (self.heights.shape[-1] - 1)
        # Continuous extension outside the grid (the heights are held constant there).
        return (inside + self.heights[:, -1] * jnp.maximum(t - end, 0.0)
                + self.heights[:, 0] * jnp.minimum(t, 0.0))


def random_road(
    key: PRNGKeyArray,
    road_class: str = "B",
    *,
    params=None,
    speed: Float[ArrayLike, ""] | None = None,
    duration: float | None = None,
    dt: float = 1e-3,
    n0: Float[ArrayLike, ""] | None = None,
    n00: Float[ArrayLike, ""] | None = None,
    gq: Float[ArrayLike, ""] | None = None,
    independent: bool | None = None,
) -> RandomRoad:
    """A random road of eq 80 for an ISO 8608 class, as filtered white noise.

    Eq 80 (with the reference frequency n0 it omits, docs/paper.md §3) is the Ornstein-Uhlenbeck
    process ``q̇ = −2π f0 q + b w(t)``, ``f0 = n00 v``. Its one-sided PSD is
    ``b²/(2π²(f0² + f²))`` for unit white noise (``E w(t)w(s) = δ(t − s)``); it equals the
    ISO 8608 target ``G_q(n0)(n/n0)⁻²/v`` at ``f = n v ≫ f0`` for ``b = 2π n0 √(G_q(n0) v / 2)``.
    That ``1/√2`` is the normalisation of the noise: the coefficient printed in eq 80,
    ``2π n0 √(G_q v)``, is right for noise of one-sided PSD 1 (two-sided ½), and would give
    twice the ISO PSD for δ-correlated unit noise. The road is scaled to the ISO target.

    The process is sampled *exactly* on the grid ``t_k = k·dt``:
    ``q_k+1 = φ q_k + s √(1 − φ²) ε_k`` with ``φ = exp(−2π f0 dt)``, ``s²`` =
    :func:`stationary_variance` and ``ε_k`` standard normal, starting at rest (``q_0 = 0``, the
    vehicle starts on level road in equilibrium; the low-frequency content becomes stationary
    after ``1/(2π f0)``, 0.7 s at 20 m/s). Compared with an SDE solved by diffrax this is
    reproducible (the key fixes the road, independent of any solver), has the exact
    statistics at the grid points for any `dt` (no discretisation bias), costs one scan, and is
    differentiable with respect to `speed`, `gq`, `n0`, `n00` by reparameterisation (the
    noise ε is fixed by the key). Between grid points the road is interpolated linearly
    (:class:`RandomRoad`); `dt` = 1 ms is 1-3 cm of road at 10-30 m/s, far below the 0.4 m
    tire contact length ``2 a_m``, and its Nyquist frequency (500 Hz) is far above the highest
    mode of the model (the ~10 Hz wheel hop and shimmy modes).

    **Arguments:**

    - `key`: a ``jax.random`` key; the same key gives the same road.
    - `road_class`: ISO class ``"A"`` ... ``"H"``, or its index 0-7 (:func:`road_class_gq`).
    - `params`: optional :class:`~memjax.models.shimmy.ShimmyParams` supplying the defaults of
      `speed` (v), `duration` (random_duration), `n0`, `n00` and `independent`
      (independent_tracks).
    - `speed`: v [m/s].
    - `duration`: time span [s] (concrete: it fixes the array length).
    - `dt`: grid spacing [s] (concrete). Default 1 ms.
    - `n0`, `n00`: reference and lower cut-off spatial frequencies [1/m] (defaults 0.1, 0.011).
    - `gq`: overrides the class value of ``G_q(n0)`` [m³].
    - `independent`: left and right tracks from independent noise (default True); False gives
      identical tracks.

    **Returns:**

    A :class:`RandomRoad` with ``N = round(duration/dt) + 1`` grid points per track.
    """
    from ._params import ShimmyParams  # the defaults of the parameter set, in one place

    defaults = params if params is not None else ShimmyParams()
    speed = defaults.v if speed is None else as_float_array(speed)
    duration = float(defaults.random_duration) if duration is None else float(duration)
    n0 = defaults.n0 if n0 is None else as_float_array(n0)
    n00 = defaults.n00 if n00 is None else as_float_array(n00)
    independent = defaults.independent_tracks if independent is None else bool(independent)
    gq = road_class_gq(road_class) if gq is None else as_float_array(gq)
    dt = float(dt)
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"random_road: dt must be finite and > 0 (got dt={dt})")
    if not (np.isfinite(duration) and duration >= dt):
        raise ValueError(f"random_road: duration must be finite and >= dt (got {duration})")
    for name, value in (("speed", speed), ("n0", n0), ("n00", n00), ("gq", gq)):
        check_positive("random_road", name, value)
    n = int(round(duration / dt)) + 1

    heights, integrals = _random_tracks(key, gq, n0, n00, speed, dt, n, independent)
    return RandomRoad(dt=dt, heights=heights, integrals=integrals, speed=speed)


@functools.partial(jax.jit, static_argnums=(5, 6, 7))
def _random_tracks(key, gq, n0, n00, speed, dt, n, independent):
    """The heights and their running integrals of :func:`random_road`'s two tracks, one
    compiled program for every road of the same length (built op by op, each road would
    compile its own recursion)."""
    noise = jax.random.normal(key, (2, n - 1), dtype=jnp.result_type(float))
    if not independent:
        noise = jnp.stack([noise[0], noise[0]])
    rate = 2.0 * jnp.pi * n00 * speed * dt
    phi = jnp.exp(-rate)
    step_std = jnp.sqrt(stationary_variance(gq, n0, n00) * -jnp.expm1(-2.0 * rate))

    def step(q, eps):
        q = phi * q + step_std * eps
        return q, q

    def track(eps):
        _, qs = jax.lax.scan(step, jnp.zeros((), eps.dtype), eps)
        return jnp.concatenate([jnp.zeros((1,), eps.dtype), qs])

    heights = jax.vmap(track)(noise)
    increments = 0.5 * dt * (heights[:, 1:] + heights[:, :-1])
    integrals = jnp.concatenate([jnp.zeros((2, 1), heights.dtype),
                                 jnp.cumsum(increments, axis=1)], axis=1)
    return heights, integrals
