"""Displacement-controlled mem-inerters δ = δ̂(x) (paper Section 2, eqs 3-4; Section 6.1)."""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from ..engine.internal import (
    as_float_array,
    as_float_arrays,
    check_finite,
    check_positive,
    is_concrete,
)
from ._common import integrate_from_zero, newton_inverse
from ._domain import AbstractDomain, check_domain


class AbstractMemInerter(AbstractDomain):
    """A displacement-controlled mem-inerter: a two-terminal element defined by a constitutive
    relation δ = δ̂(x) between the integrated momentum δ = ∫ p dt and the relative displacement
    x of its terminals (paper eqs 3-4). Its momentum is p = B_M(x) v (eq 4) and its force is
    f = B_M ẍ + Ḃ_M ẋ (eq 24).

    A concrete (final) subclass implements `delta` (with δ̂(0) = 0 and B_M(0) = δ̂'(0) > 0)
    and `inertance`, `co_energy` and `displacement`, in closed form or by the generic
    derivations from `delta`: :func:`generic_inertance` (autodiff), :func:`generic_co_energy`
    (Gauss-Legendre quadrature of order `QUADRATURE_ORDER` of memjax/elements/_common.py, 16) and
    :func:`generic_inerter_displacement` (`NEWTON_ITERATIONS`, 20, Newton steps). `momentum`,
    `force`, `energy` and `classical_co_energy` follow from those.

    All methods act elementwise on arrays, so one element can serve a batch of strokes.

    Its `domain` (:class:`~memjax.elements.AbstractDomain`) is the interval of x where δ̂ holds
    (unbounded unless a subclass says otherwise, as :class:`FluidMemInerter` does),
    `domain_margin` the two-sided distance to it.
    """

    @abc.abstractmethod
    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Constitutive relation δ̂(x): integrated momentum as a function of displacement
        (paper eq 3 and the text after it).

        **Arguments:**

        - `x`: relative displacement of the terminals [m].

        **Returns:**

        Integrated momentum δ [kg·m = N·s²].
        """

    @abc.abstractmethod
    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Incremental mem-inertance B_M(x) = dδ̂/dx (paper eq 4) [kg].

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        B_M(x), with the shape of `x`.
        """

    def momentum(
        self, x: Float[ArrayLike, "*shape"], v: Float[ArrayLike, "*shape"]
    ) -> Float[Array, "*shape"]:
        """Momentum p = dδ/dt = B_M(x) v of the mem-inerter (paper eq 4, impedance form).

        **Arguments:**

        - `x`: relative displacement [m].
        - `v`: relative velocity ẋ [m/s].

        **Returns:**

        p [N·s].
        """
        x, v = as_float_arrays(x, v)
        return self.inertance(x) * v

    def force(
        self,
        x: Float[ArrayLike, "*shape"],
        v: Float[ArrayLike, "*shape"],
        a: Float[ArrayLike, "*shape"],
    ) -> Float[Array, "*shape"]:
        """Inertial force f = dp/dt = B_M(x) ẍ + Ḃ_M(x) ẋ = B_M a + B_M'(x) v² (paper eq 24).

        The classical Lagrangian method gets B_M a + ½ B_M' v² instead (eq 28).

        **Arguments:**

        - `x`: relative displacement [m].
        - `v`: relative velocity [m/s].
        - `a`: relative acceleration [m/s²].

        **Returns:**

        f [N].
        """
        x, v, a = as_float_arrays(x, v, a)
        # The jvp along ẋ gives Ḃ_M = B_M'(x) ẋ for any subclass, closed-form or autodiff.
        b, b_dot = jax.jvp(self.inertance, (x,), (v,))
        return b * a + b_dot * v

    @abc.abstractmethod
    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated kinetic co-energy T̄*(x) = ∫_0^x δ̂(s) ds of the mem-inerter (paper eq 35)
        [J·s²]: the area under the constitutive curve in the δ-x plane. In the integrated
        Lagrangian L̄ = T̄* − V̄ it is evaluated at x = ζ̇ (eqs 43, 46).

        Default: Gauss-Legendre quadrature of fixed order 16 (exact for δ̂ polynomial of
        degree <= 31).

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        T̄*(x), with the shape of `x`.
        """

    @abc.abstractmethod
    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Inverse constitutive relation x = x̂(δ) (admittance form, paper Section 2), on the
        branch of δ̂ through the origin where B_M > 0.

        Default: 20 Newton steps from x0 = δ / B_M(0) (see `_common.newton_inverse`); `delta`
        must lie in the range of δ̂ on that branch.

        **Arguments:**

        - `delta`: integrated momentum [N·s²].

        **Returns:**

        x [m], with the shape of `delta`.
        """

    def energy(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Integrated kinetic energy T̄(δ) = ∫ x̂(δ) dδ = δ x − T̄*(x) with x = x̂(δ): the
        complementary function of `co_energy` (paper eqs 36-37), the area above the curve.

        Then T̄ + T̄* = δ x, x = dT̄/dδ and δ = dT̄*/dx (eq 37; the paper prints the two
        derivatives with T̄ and T̄* swapped).

        **Arguments:**

        - `delta`: integrated momentum [N·s²].

        **Returns:**

        T̄(δ) [J·s²], with the shape of `delta`.
        """
        delta = as_float_array(delta)
        x = self.displacement(delta)
        return delta * x - self.co_energy(x)

    def classical_co_energy(
        self, x: Float[ArrayLike, "*shape"], v: Float[ArrayLike, "*shape"]
    ) -> Float[Array, "*shape"]:
        """The classical kinetic co-energy ½ B_M(x) ẋ² (paper eq 26).

        This is *not* a state function of a mem-inerter (Section 4.1): used in a classical
        Lagrangian it yields the wrong force B_M ẍ + ½ Ḃ_M ẋ (eq 28). It is provided for the
        classical-method baseline only.

        **Arguments:**

        - `x`: relative displacement [m].
        - `v`: relative velocity [m/s].

        **Returns:**

        ½ B_M(x) v² [J].
        """
        x, v = as_float_arrays(x, v)
        return 0.5 * self.inertance(x) * v**2


def generic_inertance(element, x):
    """B_M = dδ̂/dx by automatic differentiation of `delta` 
    (for elements without a closed form)."""
    return jnp.vectorize(jax.grad(element.delta))(as_float_array(x))


def generic_co_energy(element, x):
    """T̄* by Gauss-Legendre quadrature of `delta` 
    (for elements without a closed form)."""
    return integrate_from_zero(element.delta, x)


def generic_inerter_displacement(element, delta):
    """x̂(δ) by Newton iterations on `delta` 
    (for elements without a closed form)."""
    return newton_inverse(element.delta, element.inertance, delta)


class LinearMemInerter(AbstractMemInerter):
    """A linear mem-inerter δ = b x, i.e. an ordinary inerter p = b v, f = b a (paper Section 2,
    after eq 7). T̄* = ½ b x² is then the familiar ½ b ζ̇² of an inerter in the integrated
    Lagrangian (eq 43, mass term).

    **Arguments:**

    - `b`: inertance [kg], finite and > 0.
    """

    b: Float[Array, "*batch"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        check_positive("LinearMemInerter", "b", self.b)

    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """δ̂(x) = b x."""
        return self.b * as_float_array(x)

    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """B_M(x) = b (constant)."""
        return self.b * jnp.ones_like(as_float_array(x))

    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """T̄*(x) = ½ b x² (paper eq 35)."""
        return 0.5 * self.b * as_float_array(x) ** 2

    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(δ) = δ / b."""
        return as_float_array(delta) / self.b


class PolynomialMemInerter(AbstractMemInerter):
    """A general nonlinear mem-inerter with a polynomial constitutive relation
    δ̂(x) = Σ_{k=1}^{K} a_k x^k (so δ̂(0) = 0 and B_M(0) = a_1).

    It deliberately has no closed forms: its inertance, co-energy and energy use the generic
    autodiff, quadrature and Newton derivations (:func:`generic_inertance`, ... ; exact to
    rounding for K <= 31), so it is the reference instance of that machinery. `energy` and
    `displacement` need δ to lie on the monotone branch of δ̂ through the origin.

    **Arguments:**

    - `coeffs`: (a_1, ..., a_K), a non-empty 1-D array of finite values with a_1 > 0
      [a_k in kg·m^(1-k)].
    """

    coeffs: Float[Array, " K"] = eqx.field(converter=as_float_array)

    def __check_init__(self):
        if is_concrete(self.coeffs) and (self.coeffs.ndim != 1 or self.coeffs.shape[0] == 0):
            raise ValueError(
                "PolynomialMemInerter: coeffs must be a non-empty 1-D array "
                f"(got shape {self.coeffs.shape})"
            )
        check_finite("PolynomialMemInerter", "coeffs", self.coeffs)
        if is_concrete(self.coeffs):
            check_positive("PolynomialMemInerter", "coeffs[0]", self.coeffs[0])

    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """δ̂(x) = Σ_k a_k x^k = x · polyval(a_K, ..., a_1; x)."""
        x = as_float_array(x)
        return x * jnp.polyval(self.coeffs[::-1], x)

    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """B_M = dδ̂/dx by automatic differentiation of `delta` (the generic derivation)."""
        return generic_inertance(self, x)

    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """T̄* by Gauss-Legendre quadrature of `delta` (the generic derivation)."""
        return generic_co_energy(self, x)

    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(δ) by Newton iterations on `delta` (the generic derivation)."""
        return generic_inerter_displacement(self, delta)


def _optional_array(value):
    return None if value is None else as_float_array(value)


class FluidMemInerter(AbstractMemInerter):
    """The displacement-dependent fluid mem-inerter of paper Section 6.1 (Figure 5): a piston
    of width w pushes fluid through a helical channel whose engaged length l(x) shrinks with
    the stroke x, so δ̂(x) = (b0/2)(w − x) x (eq 52) and B(x) = ρ l(x) A1²/A2 = (b0/2)(w − 2x)
    (eq 53), with A1, A2, l(x), b0 from eqs 54-57. Defaults are the prototype of Table 1.

    **Domain.** Eq 56 gives the engaged channel length l(x) = √(P_h² + (πD)²)/P_h · (w/2 − x):
    zero at x = w/2 (the channel is used up, B = 0) and the whole channel, of length
    √(P_h² + (πD)²)/P_h · w, at x = −w/2 (the piston has the full channel on it). Outside
    −w/2 < x < w/2 the model describes a negative channel, or more channel than the device has,
    so the constitutive relation holds only there: ``domain = (−w/2, w/2)`` by default, and
    `stroke_margin(x)` (= `domain_margin(x)`) is the two-sided distance min(x + w/2, w/2 − x),
    positive exactly inside. A device whose end stops sit inside that interval sets `x_lower`
    and/or `x_upper`.

    **Geometry.** The channel (diameter 2 r_h) must fit in the annulus between rod and piston
    wall, 2 r_h < (D − d)/2, and between two turns of the helix, 2 r_h < P_h, and the rod must
    be thinner than the piston, 0 < d < D: :meth:`geometry_slacks` gives the three slacks.

    All fields are differentiable array leaves, so `jax.grad` with respect to the geometry
    works. Construction validates concrete values (the positive sizes, the geometry slacks and
    the domain; skipped for tracers, so a traced sweep or sizing may evaluate infeasible
    points and flags them itself).

    **Arguments:**

    - `D`: piston diameter [m], > 0. Default 0.05.
    - `d`: piston rod diameter [m], 0 < d < D. Default 0.02.
    - `r_h`: helical channel radius [m], > 0, with 2 r_h < (D − d)/2 and 2 r_h < P_h.
      Default 0.006.
    - `P_h`: helix pitch [m], > 0. Default 0.014.
    - `w`: piston width [m], > 0. Default 0.1.
    - `rho`: fluid density [kg/m³], > 0. Default 760.
    - `x_lower`: lower end of the domain [m], −w/2 <= x_lower < 0. Default ``None``: −w/2,
      where eq 56 puts the whole channel on the piston (the paper states no end stop).
    - `x_upper`: upper end of the domain [m], 0 < x_upper <= w/2. Default ``None``: w/2, where
      the channel is used up and B(x) vanishes (eq 53).
    """

    #: The names of the geometry fields, in order (what a sweep or a sizing varies).
    GEOMETRY: ClassVar[tuple[str, ...]] = ("D", "d", "r_h", "P_h", "w", "rho")

    D: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=0.05)
    d: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=0.02)
    r_h: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=0.006)
    P_h: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=0.014)
    w: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=0.1)
    rho: Float[Array, "*batch"] = eqx.field(converter=as_float_array, default=760.0)
    x_lower: Float[Array, "*batch"] | None = eqx.field(converter=_optional_array, default=None)
    x_upper: Float[Array, "*batch"] | None = eqx.field(converter=_optional_array, default=None)

    def __check_init__(self):
        owner = "FluidMemInerter"
        for name in ("D", "r_h", "P_h", "w", "rho"):
            check_positive(owner, name, getattr(self, name))
        check_finite(owner, "d", self.d)
        if is_concrete(self.d, self.D, self.r_h, self.P_h):
            d, D = np.asarray(self.d), np.asarray(self.D)
            if not np.all((d > 0) & (d < D)):
                raise ValueError(
                    f"{owner}: d must satisfy 0 < d < D (got d={d.tolist()!r}, D={D.tolist()!r})"
                )
            r_h, P_h = np.asarray(self.r_h), np.asarray(self.P_h)
            if not np.all(2 * r_h < (D - d) / 2):
                raise ValueError(
                    f"{owner}: r_h must satisfy 2 r_h < (D - d)/2, the channel fits in the "
                    f"annulus between rod and piston wall (got r_h={r_h.tolist()!r}, "
                    f"(D - d)/4={((D - d) / 4).tolist()!r})")
            if not np.all(2 * r_h < P_h):
                raise ValueError(
                    f"{owner}: r_h must satisfy 2 r_h < P_h, the channel fits between two "
                    f"turns of the helix (got r_h={r_h.tolist()!r}, P_h={P_h.tolist()!r})")
        for name, sign in (("x_lower", -1.0), ("x_upper", 1.0)):
            end = getattr(self, name)
            if end is None or not is_concrete(end, self.w):
                continue
            e, half = np.asarray(end), 0.5 * np.asarray(self.w)
            inside = (e < 0) & (e >= -half) if sign < 0 else (e > 0) & (e <= half)
            if not np.all(inside):
                allowed = "-w/2 <= x_lower < 0" if sign < 0 else "0 < x_upper <= w/2"
                raise ValueError(f"{owner}: {name} must satisfy {allowed}, inside the stroke "
                                 f"eq 56 describes (got {name}={e.tolist()!r}, "
                                 f"w/2={half.tolist()!r})")
        check_domain(owner, *self.domain)

    @property
    def domain(self) -> tuple[Float[Array, "*batch"], Float[Array, "*batch"]]:
        """``(x_lower, x_upper)``, by default ``(−w/2, w/2)`` [m]: the strokes where the engaged
        channel length l(x) of eq 56 lies between its full length and zero."""
        half = 0.5 * self.w
        lower = -half if self.x_lower is None else self.x_lower
        upper = half if self.x_upper is None else self.x_upper
        return lower, upper

    @staticmethod
    def max_channel_radius(D: ArrayLike, d: ArrayLike, P_h: ArrayLike) -> Array:
        """min((D − d)/4, P_h/2) [m]: the channel radius r_h must stay below it, so that the
        channel fits in the annulus (2 r_h < (D − d)/2) and in the pitch (2 r_h < P_h); the
        upper bound a sizing gives r_h for the other sizes. Elementwise and traceable."""
        D, d, P_h = as_float_arrays(D, d, P_h)
        return jnp.minimum((D - d) / 4, P_h / 2)

    def geometry_slacks(self) -> dict[str, Float[Array, "*batch"]]:
        """Normalised slacks of the geometric feasibility conditions (> 0: satisfied):
        ``"d<D"``: (D − d)/D; ``"channel_in_annulus"``: ((D − d)/2 − 2 r_h)/((D − d)/2);
        ``"channel_in_pitch"``: (P_h − 2 r_h)/P_h. Elementwise and traceable (a sizing or grid
        evaluates them at traced designs)."""
        annulus = 0.5 * (self.D - self.d)
        return {"d<D": (self.D - self.d) / self.D,
                "channel_in_annulus": (annulus - 2 * self.r_h) / annulus,
                "channel_in_pitch": (self.P_h - 2 * self.r_h) / self.P_h}

    @property
    def A1(self) -> Float[Array, "*batch"]:
        """Effective piston area A1 = π (D² − d²) / 4 [m²] (paper eq 54)."""
        return 0.25 * jnp.pi * (self.D**2 - self.d**2)

    @property
    def A2(self) -> Float[Array, "*batch"]:
        """Helical channel cross-section A2 = π r_h² / 2 [m²] (paper eq 55)."""
        return 0.5 * jnp.pi * self.r_h**2

    @property
    def b0(self) -> Float[Array, "*batch"]:
        """b0 = π ρ (D² − d²)² √(P_h² + (π D)²) / (8 P_h r_h²) [kg/m] (paper eq 57)."""
        helix = jnp.sqrt(self.P_h**2 + (jnp.pi * self.D) ** 2)
        return (
            jnp.pi * self.rho * (self.D**2 - self.d**2) ** 2 * helix / (8 * self.P_h * self.r_h**2)
        )

    @property
    def max_stroke(self) -> Float[Array, "*batch"]:
        """w/2 [m]: the stroke at which B(x) = (b0/2)(w − 2x) vanishes (eq 53)."""
        return 0.5 * self.w

    def stroke_margin(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """min(x − x_lower, x_upper − x) [m] (by default min(x + w/2, w/2 − x)): positive
        exactly while x is inside the domain (`domain_margin` with the whole domain).

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        The distance to the nearer end of the domain.
        """
        return self.domain_margin(x)

    def channel_length(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Engaged helical channel length l(x) = √(P_h² + (π D)²) / P_h · (w/2 − x) [m]
        (paper eq 56; the square root is lost in the printed text, it is restored from eq 57).

        **Arguments:**

        - `x`: relative displacement [m].

        **Returns:**

        l(x), with the shape of `x`.
        """
        helix = jnp.sqrt(self.P_h**2 + (jnp.pi * self.D) ** 2)
        return helix / self.P_h * (0.5 * self.w - as_float_array(x))

    def delta(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """δ̂(x) = (b0/2)(w − x) x (paper eq 52)."""
        x = as_float_array(x)
        return 0.5 * self.b0 * (self.w - x) * x

    def inertance(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """B(x) = (b0/2)(w − 2x) (paper eq 53), in closed form."""
        x = as_float_array(x)
        return 0.5 * self.b0 * (self.w - 2 * x)

    def co_energy(self, x: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """T̄*(x) = ∫_0^x δ̂ = (b0/2)(w x²/2 − x³/3) (paper eq 35 with eq 52), in closed form."""
        x = as_float_array(x)
        return 0.5 * self.b0 * (0.5 * self.w * x**2 - x**3 / 3)

    def displacement(self, delta: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """x̂(δ) = w/2 − √(w²/4 − 2δ/b0), the root of eq 52 on the physical branch x < w/2.

        NaN for δ above the maximum b0 w²/8 reached at x = w/2.
        """
        delta = as_float_array(delta)
        half = 0.5 * self.w
        return half - jnp.sqrt(half**2 - 2 * delta / self.b0)
