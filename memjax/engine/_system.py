"""Mechanical systems defined by a Lagrangian: the integrated and the classical method.

The user writes plain JAX functions; the equations of motion are derived from them by automatic
differentiation (``jax.grad``, ``jax.jvp``), never written out by hand.

Both methods share one kernel, :func:`euler_lagrange_parts`: for a Lagrangian-like function
``ℓ(t, q, q̇)`` and a dissipation ``d(t, q, q̇)`` it returns the generalised mass matrix
``M = ∂²ℓ/∂q̇²`` and the velocity-dependent part ``h`` of the Euler-Lagrange expression, so that

    d/dt ∂ℓ/∂q̇ − ∂ℓ/∂q + ∂d/∂q̇ = M q̈ + h.

* Classical method (paper eqs 18, 22): ``q = x``, ``q̇ = v``; ``M a + h = Q``.
* Integrated method (paper eqs 46, 48, 58): ``q = ζ`` (absements), ``q̇ = ζ̇ = x``. Equation (58)
  is one time derivative of a momentum-level balance. memjax integrates it at the momentum level
  by default: with an extra state ``Π``, ``Π̇ = Q``, the balance reads ``M v + h = Π``
  (docs/paper.md §1) and needs only second derivatives of L̄. The force-level form
  ``d/dt (M v + h) = Q`` is available too (``formulation="force"``) and is what
  :meth:`IntegratedLagrangian.accelerations` evaluates.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._custom_types import Args, Array, Float, Scalar, ScalarFunction
from ._masssolve import mass_solver
from ._status import status_messages
from ._structure import MassStructure, compressed_mass, detect_structure

#: Relative pivot size below which a Cholesky factor counts as singular. The shimmy model's
#: mass matrices span about 6 decades (kg·m² of a wheel to the ~20 kg mem-inerter), so a bound
#: of 1e-12 on the squared pivot relative to the largest diagonal entry only flags matrices that
#: are singular to working precision. Override per system with ``pivot_tol``.
DEFAULT_PIVOT_TOL = 1e-12


class State(eqx.Module):
    """The physical state of a mechanical system at one instant.

    **Fields:**

    - `x`: physical coordinates (displacements, angles), shape ``(n_dof,)``. For the integrated
      method these are the rates ``ζ̇`` of the configuration variables (eqs 59-62).
    - `v`: velocities ``ẋ``, shape ``(n_dof,)``.
    - `aux`: auxiliary first-order states with their own rate function (tire slip angles, eq 78),
      shape ``(n_aux,)``.
    - `zeta`: absements ``ζ = ∫ x dt`` (integrated method only; ``None`` for the classical one).
    """

    x: Float[Array, "... n"]
    v: Float[Array, "... n"]
    aux: Float[Array, "... n_aux"]
    zeta: Float[Array, "... n"] | None = None


def euler_lagrange_parts(
    ell: ScalarFunction,
    diss: ScalarFunction | None,
    t: Scalar,
    q: Float[Array, " n"],
    qdot: Float[Array, " n"],
    args: Args,
    structure: MassStructure | None = None,
) -> tuple[Float[Array, "n n"], Float[Array, " n"]]:
    """Mass matrix and remainder of the Euler-Lagrange expression (paper eqs 18, 22, 48).

    **Arguments:**

    - `ell`: ``ℓ(t, q, q̇, args) -> scalar``.
    - `diss`: ``d(t, q, q̇, args) -> scalar`` or ``None``.
    - `t`, `q`, `qdot`, `args`: the point of evaluation.
    - `structure`: optional :class:`MassStructure`; then ``M`` takes one jvp per colour of its
      sparsity pattern instead of one per coordinate.

    **Returns:**

    ``(M, h)`` with ``M = ∂²ℓ/∂q̇²`` and
    ``h = ∂²ℓ/∂q̇∂t + (∂²ℓ/∂q̇∂q) q̇ − ∂ℓ/∂q + ∂d/∂q̇``, so that the Euler-Lagrange expression
    is ``M q̈ + h``.
    """
    n = q.shape[0]

    def momentum(t_, q_, qdot_):
        return jax.grad(ell, argnums=2)(t_, q_, qdot_, args)

    # Three derivatives of ℓ, each taken only with respect to what it needs, so that JAX's
    # symbolic zeros prune the rest: ∂ℓ/∂q (reverse mode); the explicit time derivative of the
    # momentum along (1, q̇) with q̇ held fixed, which vanishes without any computation for the
    # usual ℓ = T(q̇) − V(t, q); and the columns of M as jvps of the momentum in q̇ alone, one
    # per coordinate or one per colour of a known sparsity structure. A single batched jvp
    # along (t, q, q̇) instead would carry the potential's terms through every column of M.
    t = jnp.asarray(t, dtype=q.dtype)
    gq = jax.grad(ell, argnums=1)(t, q, qdot, args)
    _, dp_explicit = jax.jvp(lambda t_, q_: momentum(t_, q_, qdot), (t, q),
                             (jnp.ones_like(t), qdot))
    if structure is None:
        seeds = jnp.eye(n, dtype=q.dtype)
    else:
        seeds = jnp.asarray(np.array([[1.0 if j in group else 0.0 for j in range(n)]
                                      for group in structure.colours]), q.dtype)
    dps = jax.vmap(lambda s: jax.jvp(lambda qd: momentum(t, q, qd), (qdot,), (s,))[1])(seeds)
    h = dp_explicit - gq
    if structure is None:
        mass = dps.T  # column j = ∂p/∂q̇_j; symmetric for a smooth ℓ
    else:
        mass = compressed_mass(structure, lambda _: dps, q.dtype)
    if diss is not None:
        h = h + jax.grad(diss, argnums=2)(t, q, qdot, args)
    return mass, h


_euler_lagrange_parts_jit = jax.jit(euler_lagrange_parts, static_argnums=(0, 1, 6))


class AbstractLagrangianSystem(eqx.Module):
    """What the integrated and the classical method share: forces, auxiliary states, constraints.

    **Fields:**

    - `lagrangian`: ``L(t, q, q̇, args) -> scalar``.
    - `n_dof`: number of coordinates.
    - `dissipation`: ``D(t, q, q̇, args) -> scalar`` or ``None``.
    - `forces`: ``Q(t, state, args) -> (n_dof,)`` generalised forces at force level, or ``None``.
    - `aux_rate`: ``f(t, state, args) -> (n_aux,)`` rates of the auxiliary states, or ``None``.
    - `n_aux`: number of auxiliary states.
    - `constraints`: mapping ``name -> g(t, state, args) -> scalar``; the run stops with a failed
      status naming the constraint as soon as ``g <= 0`` (e.g. a mem-inerter stroke margin).
    - `names`: optional names of the coordinates (for labelled output).
    - `pivot_tol`: see :data:`DEFAULT_PIVOT_TOL`.
    - `mass_structure`: optional sparsity structure of the mass matrix (see
      :meth:`with_mass_structure`); results are the same with or without it, only faster.
    """

    lagrangian: ScalarFunction = eqx.field(static=True)
    n_dof: int = eqx.field(static=True)
    dissipation: ScalarFunction | None = eqx.field(default=None, static=True)
    forces: Callable | None = eqx.field(default=None, static=True)
    aux_rate: Callable | None = eqx.field(default=None, static=True)
    n_aux: int = eqx.field(default=0, static=True)
    constraints: tuple[tuple[str, Callable], ...] = eqx.field(
        default=(), static=True, converter=lambda c: as_constraints(c))
    names: tuple[str, ...] | None = eqx.field(default=None, static=True)
    pivot_tol: float = eqx.field(default=DEFAULT_PIVOT_TOL, static=True)
    mass_structure: MassStructure | None = eqx.field(default=None, static=True)

    def __check_init__(self):
        if not callable(self.lagrangian):
            raise ValueError("lagrangian must be a callable L(t, q, q_dot, args) -> scalar")
        if not (isinstance(self.n_dof, int) and self.n_dof >= 1):
            raise ValueError(f"n_dof must be an integer >= 1 (got {self.n_dof!r})")
        if not (isinstance(self.n_aux, int) and self.n_aux >= 0):
            raise ValueError(f"n_aux must be an integer >= 0 (got {self.n_aux!r})")
        if (self.n_aux > 0) != (self.aux_rate is not None):
            raise ValueError("aux_rate must be given if and only if n_aux > 0 "
                             f"(got n_aux={self.n_aux}, aux_rate={self.aux_rate!r})")
        if self.names is not None and len(self.names) != self.n_dof:
            raise ValueError(f"names must have n_dof={self.n_dof} entries (got {len(self.names)})")
        if not 0.0 <= self.pivot_tol < 1.0:
            raise ValueError(f"pivot_tol must satisfy 0 <= pivot_tol < 1 (got {self.pivot_tol})")

    def _el_parts(self, t, q, qdot, args):
        # Jitted: a system's functions evaluate the parts several times (vector field, state
        # conversion, accelerations, failure checks); each call with the same shapes then
        # reuses one traced program instead of tracing the derivatives of L̄ again.
        return _euler_lagrange_parts_jit(self.lagrangian, self.dissipation, t, q, qdot, args,
                                         self.mass_structure)

    def with_mass_structure(self, args: Args = None, *, seed: int = 0, samples: int = 3,
                            scale: float = 1e-2):
        """The same system, with the sparsity structure of its mass matrix detected once.

        The pattern is found numerically at `samples` random states (normal with standard
        deviation `scale`, chosen small so that the states stay inside a model's physical range,
        e.g. a mem-inerter's usable stroke) with the given `args`, outside any trace. Use it for
        speed in sweeps; the equations are unchanged (tested).
        """
        import dataclasses

        rng = np.random.default_rng(seed)
        n = self.n_dof

        def mass_at(sample):
            t, q, qdot = sample
            return euler_lagrange_parts(self.lagrangian, self.dissipation, t, q, qdot, args)[0]

        draws = [(np.asarray(rng.uniform(0, 1)), rng.normal(0, scale, n), rng.normal(0, scale, n))
                 for _ in range(samples)]
        # An ahead-of-time compiled executable runs on concrete arrays even when this is first
        # called inside a user's jit/vmap/grad trace (a plain jax.jit call would be staged).
        with jax.ensure_compile_time_eval():
            compiled = jax.jit(mass_at).lower(draws[0]).compile()
            structure = detect_structure(compiled, draws)
        return dataclasses.replace(self, mass_structure=structure)

    def with_mass_pattern(self, pattern):
        """The same system, with a sparsity pattern of its mass matrix that is known from the
        model's structure (which coordinates share an inertial element), instead of detected.

        :meth:`with_mass_structure` finds the pattern numerically and for that traces and
        compiles the dense mass matrix once per process; a model whose pattern follows from
        its elements can state it. The pattern must cover every entry that can be non-zero
        (an entry left out is taken as zero): a test of the model should compare it with
        :meth:`with_mass_structure`'s.

        **Arguments:**

        - `pattern`: ``n_dof × n_dof`` booleans, ``True`` where ``M`` may be non-zero (made
          symmetric, with the diagonal added).
        """
        import dataclasses

        pattern = np.asarray(pattern, dtype=bool)
        if pattern.shape != (self.n_dof, self.n_dof):
            raise ValueError(f"pattern must have shape (n_dof, n_dof) = ({self.n_dof}, "
                             f"{self.n_dof}) (got {pattern.shape})")
        return dataclasses.replace(self, mass_structure=MassStructure.from_pattern(pattern))

    # -- what each method provides ----------------------------------------------------------
    @abc.abstractmethod
    def mass_matrix(self, t, state: State, args: Args = None) -> Float[Array, "n n"]:
        """The generalised mass matrix ``M`` at a state."""

    @abc.abstractmethod
    def accelerations_and_ok(self, t, state: State, args: Args = None):
        """``(ẍ, ok)``: the accelerations of the force-level equations at a state, and whether
        the mass matrix there is positive definite (``ẍ`` is zero where it is not)."""

    @abc.abstractmethod
    def to_ode(self, t, state: State, args: Args, formulation: str):
        """The ODE state ``y`` handed to diffrax for a physical state."""

    @abc.abstractmethod
    def from_ode(self, t, y, args, formulation: str):
        """``(state, ok)``: the physical state of an ODE state ``y`` and whether the velocity
        solve it needed succeeded."""

    @abc.abstractmethod
    def rhs_and_state(self, t, y, args, formulation: str):
        """``(ẏ, ok, state)``: the ODE right-hand side, whether its linear solve succeeded,
        and the physical state it was evaluated at (one factorisation of the mass matrix)."""

    @abc.abstractmethod
    def initial_state(self, x0, v0, aux0=None, zeta0=None) -> State:
        """Build and check an initial :class:`State` (``aux0`` and ``zeta0`` default to zero)."""

    # -- shared by both methods --------------------------------------------------------------
    def accelerations(self, t, state: State, args: Args = None) -> Float[Array, " n"]:
        """Generalised accelerations ``ẍ`` at a state; NaN where the mass matrix is not
        positive definite (there are no accelerations there: the state is outside the
        model's domain)."""
        a, ok = self.accelerations_and_ok(t, state, args)
        return jnp.where(ok, a, jnp.nan)

    def ode_rhs(self, t, y, args, formulation: str):
        """``(ẏ, ok)``: the ODE right-hand side and whether its linear solve succeeded."""
        return self.rhs_and_state(t, y, args, formulation)[:2]

    def solve_mass(self, mass, rhs):
        """``(y, ok)``: the solution of ``M y = rhs`` by (sparse, if :attr:`mass_structure`)
        Cholesky, and whether ``M`` is positive definite (``y`` is zero where it is not).

        Differentiated, the solve reuses its factor: ``dy = M⁻¹ (db − dM y)``, two triangular
        solves per tangent instead of the derivative of the factorisation
        (``memjax/engine/_masssolve.py``)."""
        return mass_solver(self.mass_structure, self.pivot_tol)(mass, rhs)

    def mass_matrix_ok(self, t, state: State, args: Args = None):
        """Whether the mass matrix at a state is positive definite (to :attr:`pivot_tol`)."""
        return self.solve_mass(self.mass_matrix(t, state, args),
                               jnp.zeros(self.n_dof, state.x.dtype))[1]

    @property
    def status_messages(self) -> tuple[str, ...]:
        """Messages indexed by status code (see :class:`memjax.Status`)."""
        return status_messages(tuple(name for name, _ in self.constraints))

    def generalized_forces(self, t, state: State, args: Args = None) -> Float[Array, " n"]:
        """Generalised forces ``Q`` (eq 58), zero if none were given."""
        if self.forces is None:
            return jnp.zeros(self.n_dof, jnp.result_type(state.x))
        return jnp.asarray(self.forces(t, state, args))

    def aux_derivative(self, t, state: State, args: Args = None) -> Float[Array, " n_aux"]:
        if self.aux_rate is None:
            return jnp.zeros((0,), jnp.result_type(state.x))
        return jnp.asarray(self.aux_rate(t, state, args))

    def constraint_margins(self, t, state: State, args: Args = None) -> tuple[Scalar, ...]:
        return tuple(jnp.asarray(g(t, state, args)) for _, g in self.constraints)

    def check_state(self, state: State, *, batched: bool = False, owner: str = "state") -> None:
        """Raise `ValueError` unless the state's arrays have this system's shapes: ``(n_dof,)``
        for `x`, `v` (and `zeta`, integrated method), ``(n_aux,)`` for `aux`; with `batched`,
        one leading batch axis before each. `owner` names the state in the message."""
        fields = [("x", state.x, self.n_dof), ("v", state.v, self.n_dof),
                  ("aux", state.aux, self.n_aux)]
        if isinstance(self, IntegratedLagrangian):
            if state.zeta is None:
                raise ValueError(f"{owner}.zeta must be given for the integrated method "
                                 f"(shape ({self.n_dof},); see initial_state)")
            fields.append(("zeta", state.zeta, self.n_dof))
        for field, value, n in fields:
            shape = jnp.shape(value)
            ok = (len(shape) == 2 and shape[1:] == (n,)) if batched else shape == (n,)
            if not ok:
                wanted = f"(B, {n})" if batched else f"({n},)"
                raise ValueError(f"{owner}.{field} must have shape {wanted} "
                                 f"({'n_aux' if field == 'aux' else 'n_dof'}={n}; "
                                 f"got shape {shape})")

    def _checked_state(self, x0, v0, aux0, zeta) -> State:
        names = {"x": "x0", "v": "v0", "aux": "aux0", "zeta": "zeta0"}
        arrays = {}
        for field, value in (("x", x0), ("v", v0), ("aux", aux0), ("zeta", zeta)):
            if value is None:
                arrays[field] = None
                continue
            try:
                arrays[field] = jnp.asarray(value, dtype=float)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"initial_state: {names[field]} must be an array of numbers "
                                 f"({exc})") from None
        x0 = arrays["x"]
        aux0 = jnp.zeros(self.n_aux, x0.dtype) if arrays["aux"] is None else arrays["aux"]
        for field, value, n in (("x", x0, self.n_dof), ("v", arrays["v"], self.n_dof),
                                ("aux", aux0, self.n_aux), ("zeta", arrays["zeta"], self.n_dof)):
            if value is not None and jnp.shape(value) != (n,):
                raise ValueError(f"initial_state: {names[field]} must have shape ({n},) "
                                 f"({'n_aux' if field == 'aux' else 'n_dof'}={n}; got shape "
                                 f"{jnp.shape(value)})")
        return State(x=x0, v=arrays["v"], aux=aux0, zeta=arrays["zeta"])


class ClassicalLagrangian(AbstractLagrangianSystem):
    """The classical Lagrangian method (paper eqs 18, 22): ``L = T*(ẋ) − V(x)``, Rayleigh ``D``.

    ``lagrangian(t, x, v, args)`` and ``dissipation(t, x, v, args)`` are functions of the
    physical coordinates and velocities. For a mem-inerter the classical co-energy
    ``½ B(x) ẋ²`` (eq 26) gives the inertial force ``B ẍ + ½ Ḃ ẋ`` (eq 28): the factor ½ that
    the integrated method corrects.
    """

    def mass_matrix(self, t, state: State, args: Args = None):
        return self._el_parts(t, state.x, state.v, args)[0]

    def accelerations_and_ok(self, t, state: State, args: Args = None):
        """``(ẍ, ok)`` with ``ẍ`` solving ``M ẍ = Q − h`` (eq 22)."""
        mass, h = self._el_parts(t, state.x, state.v, args)
        q = self.generalized_forces(t, state, args)
        return self.solve_mass(mass, q - h)

    def initial_state(self, x0, v0, aux0=None, zeta0=None) -> State:
        """Build and check an initial :class:`State` (``aux0`` defaults to zero; the classical
        method has no absements, `zeta0` is ignored)."""
        return self._checked_state(x0, v0, aux0, None)

    # -- the ODE handed to diffrax: y = (x, v, aux) ------------------------------------------
    def to_ode(self, t, state: State, args: Args, formulation: str):
        del formulation
        return (state.x, state.v, state.aux)

    def from_ode(self, t, y, args, formulation: str = "force"):
        del formulation
        x, v, aux = y
        return State(x=x, v=v, aux=aux), jnp.asarray(True)

    def rhs_and_state(self, t, y, args, formulation: str):
        state, _ = self.from_ode(t, y, args, formulation)
        a, ok = self.accelerations_and_ok(t, state, args)
        return (state.v, a, self.aux_derivative(t, state, args)), ok, state


class IntegratedLagrangian(AbstractLagrangianSystem):
    """The integrated Lagrangian method (paper eqs 46, 48, 58).

    ``lagrangian(t, ζ, ζ̇, args)`` is the integrated Lagrangian ``L̄ = T̄* − V̄`` of the
    absements ``ζ`` and their rates ``ζ̇ = x``, built from memory state functions (eqs 35-42):
    ``∫₀^ζ̇ δ̂(x) dx`` for a mem-inerter, ``½ m ζ̇²`` for a mass, ``½ k ζ²`` for a spring.
    ``dissipation(t, ζ, ζ̇, args)`` is the integrated dissipation ``D̄`` (eq 48), e.g.
    ``½ c ζ̇²`` for a linear damper. ``forces(t, state, args)`` are the force-level generalised
    forces ``Q`` of eq 58. Explicit time dependence of L̄ is allowed (the integrated road ξ(t)
    in V̄, eq 64).
    """

    def initial_state(self, x0, v0, aux0=None, zeta0=None) -> State:
        """Build and check an initial :class:`State` (``aux0`` and ``zeta0`` default to zero:
        ζ = ∫₀ᵗ x dτ, eqs 59-62, so ζ(0) = 0 unless the user says otherwise)."""
        if zeta0 is None:
            zeta0 = jnp.zeros(np.shape(x0), float)
        return self._checked_state(x0, v0, aux0, zeta0)

    def _parts(self, t, zeta, x, args):
        return self._el_parts(t, zeta, x, args)

    def mass_matrix(self, t, state: State, args: Args = None):
        return self._parts(t, state.zeta, state.x, args)[0]

    def momentum_residual(self, t, state: State, args: Args = None) -> Float[Array, " n"]:
        """Momentum-level Euler-Lagrange expression ``d/dt ∂L̄/∂ζ̇ − ∂L̄/∂ζ + ∂D̄/∂ζ̇`` (eq 48)."""
        mass, h = self._parts(t, state.zeta, state.x, args)
        return mass @ state.v + h

    def accelerations_and_ok(self, t, state: State, args: Args = None):
        """``(ẍ, ok)`` of the force-level equations (58)."""

        def residual(t_, zeta_, x_, v_):
            mass, h = self._parts(t_, zeta_, x_, args)
            return mass @ v_ + h, mass

        # d/dt of the residual at ẍ = 0, and M = ∂(residual)/∂v, from one jvp (eq 58).
        (_, mass), (rdot, _) = jax.jvp(
            residual, (t, state.zeta, state.x, state.v),
            (jnp.ones_like(t), state.x, state.v, jnp.zeros_like(state.v)))
        q = self.generalized_forces(t, state, args)
        return self.solve_mass(mass, q - rdot)

    # -- the ODE handed to diffrax ----------------------------------------------------------
    # formulation="momentum": y = (ζ, x, Π, aux) with Π̇ = Q and M v + h = Π.
    # formulation="force":    y = (ζ, x, v, aux) with M ẍ = Q − d/dt(M v + h)|ẍ=0.
    def to_ode(self, t, state: State, args: Args, formulation: str):
        if formulation == "momentum":
            return (state.zeta, state.x, self.momentum_residual(t, state, args), state.aux)
        return (state.zeta, state.x, state.v, state.aux)

    def from_ode(self, t, y, args, formulation: str = "momentum"):
        zeta, x, third, aux = y
        if formulation == "momentum":
            mass, h = self._parts(t, zeta, x, args)
            v, ok = self.solve_mass(mass, third - h)
        else:
            v, ok = third, jnp.asarray(True)
        return State(x=x, v=v, aux=aux, zeta=zeta), ok

    def rhs_and_state(self, t, y, args, formulation: str):
        state, ok = self.from_ode(t, y, args, formulation)
        if formulation == "momentum":
            third = self.generalized_forces(t, state, args)
        else:
            third, ok = self.accelerations_and_ok(t, state, args)
        return (state.x, state.v, third, self.aux_derivative(t, state, args)), ok, state


def as_constraints(constraints: Mapping[str, Callable] | None) -> tuple[tuple[str, Callable], ...]:
    """Normalise a ``{name: g}`` mapping to the hashable tuple stored on a system."""
    if constraints is None:
        return ()
    items = tuple(constraints.items() if isinstance(constraints, Mapping) else constraints)
    for name, g in items:
        if not callable(g):
            raise ValueError(f"constraints[{name!r}] must be callable g(t, state, args)")
    return items
