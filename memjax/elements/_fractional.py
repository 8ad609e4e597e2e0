"""Fractional-order memory elements of the periodic table (paper Fig 2) and their causal
left-Caputo generalised forces (the dissipation and potential terms of eq 50).

A fractional element of order α is a mem-damper or mem-spring whose constitutive relation
takes, in place of its integer-order argument, the left Caputo derivative of order α of the
absement (or the matching fractional integral, eq 15 with t_A = 0):

- :class:`FractionalMemDamper`: ``p = p̂(ᶜD^α ζ)``; at α = 1, ``ᶜD^1 ζ = x`` and this is the
  mem-damper ``p = p̂(x)`` (eq 6); as α → 0 it tends to the mem-spring ``p = p̂(ζ)``.
- :class:`FractionalMemSpring`: ``p = p̂(I^(1−α) ζ)``; at α = 1 this is the mem-spring
  ``p = p̂(ζ)`` (eq 7); as α → 0 it tends to the element of order −1, ``p = p̂(∫ζ dt)``.

Both are ``p = p̂(y)`` with ``y = I^(1−α) u``, where ``u = x`` (mem-damper) or ``u = ζ``
(mem-spring), and their force is ``f = dp/dt = p̂'(y) ẏ``. ``y`` comes from the
sum-of-exponentials states of a :class:`~memjax.elements.CaputoKernel` driven by ``u``; a
model adds those states as auxiliary states (``aux_rate``/``n_aux`` of
:class:`memjax.IntegratedLagrangian`) and ``−f`` (times the element's lever arm) as a
generalised force. The memory state function of eq 50 is that of the integer-order element at
the fractional argument: ``D̄(y) = ∫_0^y p̂`` (eq 41) or ``V̄(y) = ∫_0^y p̂`` (eq 38), with
``∂D̄/∂y = p``.

The history starts at t = 0 with the element at rest: ``u(0) = 0`` (zero deflection of a
damper, zero absement of a spring, which the integrated method has by construction). Then
``ẏ = ᶜD^α x`` for the mem-damper, the Caputo derivative of the deflection. The right Caputo
derivative terms of eq 50 are not represented (see ``docs/fractional.md``).
"""
# jaxtyping shape strings ("*shape", "n n") are not Python expressions, which pyflakes
# (F722) misreads as broken forward references; diffrax ignores F722 project-wide.
# ruff: noqa: F722

import abc

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float

from ._caputo import MIN_RATE, SPACING, CaputoKernel
from ._domain import AbstractDomain
from ._memdamper import AbstractMemDamper
from ._memspring import AbstractMemSpring

#: Default largest rate of a fractional element's kernel [1/s], lower than the bare kernel's
#: :data:`MAX_RATE`: the fastest kernel state limits an explicit solver's step to a few times
#: ``1/max_rate``, and at 1e4 /s a run of several seconds fits in :func:`memjax.simulate`'s
#: default step limit under its default adaptive Tsit5. Rates above the grid are lumped into an
#: instantaneous term, which is accurate for signals far slower than ``max_rate`` and wrong in
#: the first ~10/max_rate seconds (docs/fractional.md). Pass ``max_rate=MAX_RATE`` with a stiff
#: solver for the full grid, or ``max_rate`` ≈ 2/step with fixed explicit steps.
ELEMENT_MAX_RATE = 1e4


class AbstractFractionalElement(AbstractDomain):
    """What the fractional mem-damper and mem-spring share: ``p = p̂(y)``, ``y = I^(1−α) u``,
    the history of ``u`` carried by the states of :attr:`kernel`.

    Its `domain` is that of the integer-order law p̂, on the fractional argument y (the law is
    the same function of a different argument); `domain_margin(y)` the distance to it.

    Subclasses give the kernel and the integer-order constitutive relation
    (:meth:`momentum_of`, :meth:`incremental_of`). All methods act elementwise; the states
    carry one trailing axis of length :attr:`n_states`.
    """

    kernel: eqx.AbstractVar[CaputoKernel]

    @abc.abstractmethod
    def momentum_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """The integer-order constitutive relation ``p̂(y)`` [N·s]."""

    @abc.abstractmethod
    def incremental_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Its slope ``p̂'(y)`` (the mem-damping C_M of eq 6 or mem-stiffness K_M of eq 7)."""

    @property
    def alpha(self) -> Float[Array, "*batch"]:
        """The order α (0 < α ≤ 1)."""
        return self.kernel.alpha

    @property
    def n_states(self) -> int:
        """Number of auxiliary states of one element."""
        return self.kernel.n_states

    def initial_states(self, shape: tuple[int, ...] = ()) -> Float[Array, "*shape m"]:
        """Zero states: the history begins at t = 0 (lower terminal t_A of eq 15)."""
        return jnp.zeros(tuple(shape) + (self.n_states,))

    def state_rates(self, states: Float[ArrayLike, "*shape m"],
                    u: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape m"]:
        """Rates of the element's states, driven by its input ``u`` (see
        :meth:`CaputoKernel.mode_rates`).

        **Arguments:**

        - `states`: the element's states; `u`: the input (deflection or absement).

        **Returns:**

        Their rates, with the shape of `states`.
        """
        return self.kernel.mode_rates(states, u)

    def fractional_variable(self, states: Float[ArrayLike, "*shape m"],
                            u: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``y = I^(1−α) u``, the argument of the constitutive relation.

        **Arguments:**

        - `states`: the element's states; `u`: the input at the same instant.

        **Returns:**

        y, with the shape of `u`.
        """
        return self.kernel.integral(states, u)

    def momentum(self, states: Float[ArrayLike, "*shape m"],
                 u: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Momentum ``p = p̂(y)`` [N·s]: the ``∂D̄/∂(ᶜD^α ζ)`` (or ``∂V̄/∂y``) term of eq 50.

        **Arguments:**

        - `states`: the element's states; `u`: the input at the same instant.

        **Returns:**

        p, with the shape of `u`.
        """
        return self.momentum_of(self.fractional_variable(states, u))

    def force(self, states: Float[ArrayLike, "*shape m"], u: Float[ArrayLike, "*shape"],
              u_dot: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """Element force ``f = dp/dt = p̂'(y) ẏ`` [N], the causal left-Caputo generalised force
        of the element.

        **Arguments:**

        - `states`: the element's states.
        - `u`, `u_dot`: the input and its rate at the same instant.

        **Returns:**

        f, with the shape of `u`.
        """
        y = self.fractional_variable(states, u)
        return self.incremental_of(y) * self.kernel.integral_rate(states, u, u_dot)


class FractionalMemDamper(AbstractFractionalElement):
    """A fractional-order mem-damper (paper Fig 2): ``p = p̂(ᶜD^α ζ)``, i.e. the mem-damper of
    Section 2 with its displacement x replaced by ``ᶜD^α ζ = I^(1−α) x``; its force is
    ``f = C_M(y) ᶜD^α x`` with ``y = ᶜD^α ζ`` (eq 15 with t_A = 0, x(0) = 0). With a
    :class:`~memjax.elements.LinearDamper` ``c`` this is the fractional (Scott-Blair) damper
    ``f = c ᶜD^α x``, c in N·s^α/m. At α = 1 it is the integer-order mem-damper (eq 6) exactly.

    Its memory state function is the integrated dissipation of eq 41 at the fractional argument,
    :meth:`integrated_dissipation` (the D̄ of eq 50).

    **Arguments:**

    - `damper`: the integer-order mem-damper p̂ (any
      :class:`~memjax.elements.AbstractMemDamper`).
    - `alpha`: order α, 0 < α ≤ 1.
    - `min_rate`, `max_rate`, `spacing`: the rate grid of the :class:`CaputoKernel`; the
      default `max_rate` is :data:`ELEMENT_MAX_RATE` (works with :func:`memjax.simulate`'s
      defaults), not the kernel's.
    """

    damper: AbstractMemDamper
    kernel: CaputoKernel

    def __init__(self, damper: AbstractMemDamper, alpha: ArrayLike, *,
                 min_rate: float = MIN_RATE, max_rate: float = ELEMENT_MAX_RATE,
                 spacing: float = SPACING):
        if not isinstance(damper, AbstractMemDamper):
            raise ValueError("FractionalMemDamper: damper must be an AbstractMemDamper "
                             f"(got {type(damper).__name__})")
        self.damper = damper
        self.kernel = CaputoKernel(alpha, min_rate=min_rate, max_rate=max_rate,
                                   spacing=spacing)

    @property
    def domain(self):
        """The domain of the integer-order mem-damper's p̂, on y = ᶜD^α ζ."""
        return self.damper.domain

    def momentum_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``p̂(y)`` of the integer-order mem-damper."""
        return self.damper.momentum(y)

    def incremental_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``C_M(y) = dp̂/dy`` (eq 6)."""
        return self.damper.damping(y)

    def integrated_dissipation(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``D̄(y) = ∫_0^y p̂`` (eq 41) at ``y = ᶜD^α ζ``, the dissipation function of eq 50:
        ``∂D̄/∂(ᶜD^α ζ) = p``.

        **Arguments:**

        - `y`: ``ᶜD^α ζ`` [m·s^(1−α)].

        **Returns:**

        D̄(y), with the shape of `y`.
        """
        return self.damper.integrated_dissipation(y)


class FractionalMemSpring(AbstractFractionalElement):
    """A fractional-order mem-spring (paper Fig 2): ``p = p̂(I^(1−α) ζ)``, the mem-spring of eq 7
    with its absement ζ replaced by the fractional integral ``I^(1−α) ζ = ᶜD^(α−1) ζ``; its force
    is ``f = K_M(y) ẏ`` with ``ẏ = I^(1−α) x`` (ζ(0) = 0). With a
    :class:`~memjax.elements.LinearSpring` ``k`` the force is ``f = k I^(1−α) x`` [k in
    N/(m·s^(1−α))], between Hooke's spring (α = 1, exactly) and the absement spring ``f = k ζ``
    (α → 0).

    Its memory state function is the integrated potential energy of eq 38 at the fractional
    argument, :meth:`integrated_energy`.

    **Arguments:**

    - `spring`: the integer-order mem-spring p̂ (any :class:`~memjax.elements.AbstractMemSpring`).
    - `alpha`: order α, 0 < α ≤ 1.
    - `min_rate`, `max_rate`, `spacing`: the rate grid of the :class:`CaputoKernel`; the
      default `max_rate` is :data:`ELEMENT_MAX_RATE`, as for :class:`FractionalMemDamper`.
    """

    spring: AbstractMemSpring
    kernel: CaputoKernel

    def __init__(self, spring: AbstractMemSpring, alpha: ArrayLike, *,
                 min_rate: float = MIN_RATE, max_rate: float = ELEMENT_MAX_RATE,
                 spacing: float = SPACING):
        if not isinstance(spring, AbstractMemSpring):
            raise ValueError("FractionalMemSpring: spring must be an AbstractMemSpring "
                             f"(got {type(spring).__name__})")
        self.spring = spring
        self.kernel = CaputoKernel(alpha, min_rate=min_rate, max_rate=max_rate,
                                   spacing=spacing)

    @property
    def domain(self):
        """The domain of the integer-order mem-spring's p̂, on y = I^(1−α) ζ."""
        return self.spring.domain

    def momentum_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``p̂(y)`` of the integer-order mem-spring."""
        return self.spring.momentum(y)

    def incremental_of(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``K_M(y) = dp̂/dy`` (eq 7)."""
        return self.spring.stiffness(y)

    def integrated_energy(self, y: Float[ArrayLike, "*shape"]) -> Float[Array, "*shape"]:
        """``V̄(y) = ∫_0^y p̂`` (eq 38) at ``y = I^(1−α) ζ``.

        **Arguments:**

        - `y`: ``I^(1−α) ζ`` [m·s^(2−α)].

        **Returns:**

        V̄(y), with the shape of `y`.
        """
        return self.spring.integrated_energy(y)
