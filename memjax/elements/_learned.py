"""A learnable mem-inerter: the constitutive relation δ̂(x) as a monotone spline whose memory
state function is exact (paper eqs 3-4, 35), so that it can be fitted to measured histories
inside the integrated Lagrangian and stay self-adjoint (Section 4.2)."""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import as_float_array, check_finite, check_positive, is_concrete
from ._meminerter import AbstractMemInerter, generic_inerter_displacement


def _check_knots(owner: str, knots) -> None:
    if not is_concrete(knots):
        return
    k = np.asarray(knots)
    if k.ndim != 1 or k.shape[0] < 2:
        raise ValueError(f"{owner}: knots must be a 1-D array of at least 2 values "
                         f"(got shape {k.shape})")
    if not np.all(np.isfinite(k)):
        raise ValueError(f"{owner}: knots must be finite (got {k.tolist()!r})")
    if not np.all(np.diff(k) > 0):
        raise ValueError(f"{owner}: knots must be strictly increasing (got {k.tolist()!r})")
    if not (k[0] < 0 < k[-1]):
        raise ValueError(f"{owner}: knots must span x = 0, knots[0] < 0 < knots[-1] "
                         f"(got knots[0]={k[0]!r}, knots[-1]={k[-1]!r})")


class SplineMemInerter(AbstractMemInerter):
    """A mem-inerter whose incremental mem-inertance B(x) = dδ̂/dx (eq 4) is the piecewise-
    linear interpolant of positive values b_k = exp(θ_k) on fixed knots t_0 < ... < t_n (the
    domain [t_0, t_n], with t_0 < 0 < t_n). Then δ̂(x) = ∫_0^x B (δ̂(0) = 0) is piecewise
    quadratic and the memory state function T̄*(x) = ∫_0^x δ̂ (eq 35) piecewise cubic, both in
    closed form on each segment.

    Why this form rather than a neural network: (i) B > 0 on the whole domain by construction
    (a piecewise-linear interpolant of positive values is a convex combination of them), so
    δ̂ is strictly increasing and invertible there; (ii) δ̂ and T̄* are exact integrals of B,
    not quadratures, so the mass term ∂²T̄*/∂ζ̇² = B of the integrated Lagrangian is exactly
    the fitted inertance and L̄ is self-adjoint by construction (it is a Lagrangian); (iii) the
    parameters θ enter linearly through b_k = exp(θ_k): the least-squares problem is smooth,
    each θ_k acts locally (near t_k), and log values make a fit's steps relative, as the
    inertance spans orders of magnitude between devices; (iv) a law the spline represents
    exactly (any B linear in x, such as the fluid mem-inerter's eq 53) is recovered exactly.
    B is continuous but its slope B' jumps at the knots, so the force B a + B' v² (eq 24) is
    piecewise smooth; a fixed-step solver sees this as a small local error at each crossing.

    Outside the knot domain B is held at its end values (δ̂ continues linearly, still
    increasing). That extension is not identified by data that stay inside the domain, so
    `stroke_margin` (positive inside, on both sides) lets a simulation stop at its edge, as the
    fluid mem-inerter's does at x = w/2.

    **Arguments:**

    - `knots`: (n+1,) strictly increasing, finite, with knots[0] < 0 < knots[-1] [m].
    - `log_inertance`: (n+1,) θ_k = log(b_k / 1 kg), finite, so b_k = B(t_k) = exp(θ_k) [kg].
    """

    knots: Float[Array, " K"] = eqx.field(converter=as_float_array)
    log_inertance: Float[Array, " K"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        owner = "SplineMemInerter"
        _check_knots(owner, self.knots)
        check_finite(owner, "log_inertance", self.log_inertance)
        if is_concrete(self.log_inertance, self.knots) and (
                np.shape(self.log_inertance) != np.shape(self.knots)):
            raise ValueError(f"{owner}: log_inertance must have the shape of knots "
                             f"{np.shape(self.knots)} (got {np.shape(self.log_inertance)})")

    @classmethod
    def from_inertance(cls, knots: Float[ArrayLike, " K"],
                       inertance: Float[ArrayLike, " K"]) -> SplineMemInerter:
        """The spline through given inertance values B(t_k) = `inertance` (each finite, > 0)
        [kg] at `knots` [m]."""
        inertance = as_float_array(inertance)
        check_positive("SplineMemInerter", "inertance", inertance)
        return cls(knots, jnp.log(inertance))

    @classmethod
    def interpolating(cls, element: AbstractMemInerter,
                      knots: Float[ArrayLike, " K"]) -> SplineMemInerter:
        """The spline whose B interpolates `element`'s inertance at `knots` (B must be > 0
        there): a reference for, or the starting point of, a fit."""
        knots = as_float_array(knots)
        _check_knots("SplineMemInerter", knots)
        return cls.from_inertance(knots, element.inertance(knots))

    @property
    def values(self) -> Float[Array, " K"]:
        """b_k = B(t_k) = exp(θ_k) [kg]."""
        return jnp.exp(self.log_inertance)

    @property
    def max_stroke(self) -> Float[Array, ""]:
        """t_n [m]: the upper end of the domain of the fitted law."""
        return self.knots[-1]

    @property
    def min_stroke(self) -> Float[Array, ""]:
        """t_0 [m]: the lower end of the domain of the fitted law."""
        return self.knots[0]

    @property
    def domain(self) -> tuple[Float[Array, ""], Float[Array, ""]]:
        """``(t_0, t_n)`` [m]: the knot interval, where the law is fitted (outside it, B is
        held at its end values, which the data do not identify)."""
        return self.knots[0], self.knots[-1]

    def stroke_margin(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """min(x − t_0, t_n − x) [m]: positive exactly inside the knot domain
        (`domain_margin` with the whole domain)."""
        return self.domain_margin(x)

    def _tables(self):
        """Per knot: b_k, the slope s_k of B on [t_k, t_{k+1}] (0 past t_n), Δ_k = ∫_{t_0}^{t_k}
        B and E_k = ∫_{t_0}^{t_k} Δ, all from t_0, in closed form per segment."""
        t, b = self.knots, self.values
        h = jnp.diff(t)
        s = jnp.diff(b) / h
        d_seg = b[:-1] * h + 0.5 * s * h**2
        delta_k = jnp.concatenate([jnp.zeros(1, b.dtype), jnp.cumsum(d_seg)])
        e_seg = delta_k[:-1] * h + 0.5 * b[:-1] * h**2 + s * h**3 / 6
        energy_k = jnp.concatenate([jnp.zeros(1, b.dtype), jnp.cumsum(e_seg)])
        return b, jnp.concatenate([s, jnp.zeros(1, b.dtype)]), delta_k, energy_k

    def _local(self, x):
        """Segment of x and the offset u = x − t_i; left of t_0 the segment is the constant
        extension (slope 0)."""
        t = self.knots
        i = jnp.clip(jnp.searchsorted(t, x, side="right") - 1, 0, t.shape[0] - 1)
        return i, x - t[i], x < t[0]

    def _from_t0(self, x):
        """B(x), Δ(x) = ∫_{t_0}^x B and E(x) = ∫_{t_0}^x Δ."""
        b, s, delta_k, energy_k = self._tables()
        i, u, left = self._local(x)
        si = jnp.where(left, 0.0, s[i])
        bi = b[i]
        B = bi + si * u
        D = delta_k[i] + bi * u + 0.5 * si * u**2
        E = energy_k[i] + delta_k[i] * u + 0.5 * bi * u**2 + si * u**3 / 6
        return B, D, E

    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """δ̂(x) = ∫_0^x B = Δ(x) − Δ(0) (piecewise quadratic, exact)."""
        x = as_float_array(x)
        _, D, _ = self._from_t0(x)
        _, D0, _ = self._from_t0(jnp.zeros((), x.dtype))
        return D - D0

    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """B(x): the piecewise-linear interpolant of b_k (> 0 everywhere)."""
        B, _, _ = self._from_t0(as_float_array(x))
        return B

    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """T̄*(x) = ∫_0^x δ̂ = E(x) − E(0) − Δ(0) x (paper eq 35; piecewise cubic, exact)."""
        x = as_float_array(x)
        _, _, E = self._from_t0(x)
        _, D0, E0 = self._from_t0(jnp.zeros((), x.dtype))
        return E - E0 - D0 * x

    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(δ) by Newton iterations on `delta` (δ̂ is increasing on the whole line)."""
        return generic_inerter_displacement(self, delta)
