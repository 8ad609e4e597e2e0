"""Linearisation of a memjax system about an equilibrium: ``ż = A (z − z*)`` in the physical
state ``z = (x, v, aux)``.

Which state to linearise in. Both methods define the same physical motion ``(x(t), v(t))``
plus the auxiliary states (tire slip, eq 78). The integrated method's ODE state is
``(ζ, x, Π, aux)`` (momentum level) or ``(ζ, x, v, aux)`` (force level, eq 58); its extra
coordinates are not dynamics of their own:

- ``ζ = ∫ x dt`` are absements (eqs 59-62). ``ζ̇ = x`` adds ``n`` pure integrators, i.e. ``n``
  zero eigenvalues that say only that a history integral of a bounded motion drifts. In the
  force-level equations (58) ζ enters through ``d/dt ∂L̄/∂ζ``, which for a V̄ quadratic in ζ
  (springs, ``½ k ζ²``; the road's ξ(t)) is ``K x`` and does not depend on ζ at all: the
  accelerations ``system.accelerations(t, state, args)`` are a function of ``(x, v, aux)``.
  memjax checks this instead of assuming it: :attr:`Linearization.zeta_jacobian` is
  ``∂ż/∂ζ`` at the equilibrium (zero for the shimmy model; a non-zero value means V̄ is not
  quadratic in ζ and the state ``(x, v, aux)`` alone does not close).
- ``Π`` is the momentum-level residual, a function of ``(ζ, x, v)``: it is a change of
  variables, not a state.

So the linearisation is ``A = ∂f/∂z`` with ``f(z) = (v, ẍ(x, v, aux), aux_rate(x, v, aux))``,
``ẍ`` from eq 58 (integrated) or eq 22 (classical), taken by ``jax.jacfwd``. The two methods
differ in the mem-inerter force only by a term quadratic in the stroke velocity
(``B ẍ + Ḃ ẋ`` against ``B ẍ + ½ Ḃ ẋ``, eqs 24, 28), which has no linear part about a state at
rest: their linearisations about the same equilibrium coincide (tested).

Structural zeros. A coordinate without restoring force (a massless node between a
mem-inerter and a damper, a free rigid-body coordinate) gives a zero column of ``A``: moving it
changes no force. Its eigenvalue is exactly zero and its row feeds nothing back, so removing
its row and column leaves the other eigenvalues unchanged (``A`` is block triangular in that
ordering). :meth:`Linearization.reduced` does this and records what was removed and why.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

import memjax


def _state_labels(system) -> tuple[str, ...]:
    names = system.names or tuple(f"q{j}" for j in range(system.n_dof))
    aux = tuple(f"aux{j}" for j in range(system.n_aux))
    return tuple(names) + tuple(f"d({name})/dt" for name in names) + aux


def vector_field(system, t, z: Float[Array, " m"], args, zeta=None) -> Float[Array, " m"]:
    """First-order vector field ``ż = f(z)`` of a system in its physical state
    ``z = (x, v, aux)`` (see the module docstring).

    **Arguments:**

    - `system`: a :class:`memjax.IntegratedLagrangian` or :class:`memjax.ClassicalLagrangian`.
    - `t`: time.
    - `z`: ``concatenate([x, v, aux])``, shape ``(2 n_dof + n_aux,)``.
    - `args`: the system's ``args``.
    - `zeta`: absements (integrated method; default zero). Held fixed: they are not part of
      ``z``.

    **Returns:**

    ``concatenate([v, ẍ, aux_rate])`` (eqs 58 or 22, and the auxiliary rates).
    """
    n = system.n_dof
    x, v, aux = z[:n], z[n:2 * n], z[2 * n:]
    if isinstance(system, memjax.IntegratedLagrangian) and zeta is None:
        zeta = jnp.zeros_like(x)
    if not isinstance(system, memjax.IntegratedLagrangian):
        zeta = None
    state = memjax.State(x=x, v=v, aux=aux, zeta=zeta)
    acc = system.accelerations(t, state, args)
    return jnp.concatenate([v, acc, system.aux_derivative(t, state, args)])


class Linearization(eqx.Module):
    """A system linearised about an equilibrium ``z*``: ``ż ≈ A (z − z*)``.

    **Fields:**

    - `matrix`: ``A = ∂f/∂z`` at ``z*`` (:func:`vector_field`), shape ``(m, m)``.
    - `equilibrium`: ``z* = (x*, v*, aux*)``, shape ``(m,)``.
    - `residual`: ``f(z*)``; zero at an equilibrium (a non-zero value means the point is not
      one, and ``A`` describes a moving state).
    - `mass`: generalised mass matrix at ``z*`` (``∂²L̄/∂ζ̇²`` or ``∂²L/∂ẋ²``), shape
      ``(n, n)``; it weights the mode shapes by kinetic energy (:func:`modal_analysis`).
    - `zeta_jacobian`: ``∂f/∂ζ`` at ``z*`` (integrated method; zeros for the classical one).
    - `labels`: names of the states, e.g. ``("theta1", ..., "d(theta1)/dt", ..., "aux0")``.
    - `n_dof`: number of coordinates ``n``.
    - `kept`: indices (into the full state) of the states ``A`` is written in.
    - `removed`: ``(label, reason)`` of each state removed by :meth:`reduced`.
    """

    matrix: Float[Array, "... m m"]
    equilibrium: Float[Array, "... m"]
    residual: Float[Array, "... m"]
    mass: Float[Array, "... n n"]
    zeta_jacobian: Float[Array, "... m n"]
    labels: tuple[str, ...] = eqx.field(static=True)
    n_dof: int = eqx.field(static=True)
    kept: tuple[int, ...] = eqx.field(static=True)
    removed: tuple[tuple[str, str], ...] = eqx.field(static=True, default=())

    @property
    def coordinate_index(self) -> tuple[int, ...]:
        """For each state in `kept`, its coordinate (0..n-1) for positions and velocities, or
        -1 for auxiliary states."""
        n = self.n_dof
        return tuple(k if k < n else (k - n if k < 2 * n else -1) for k in self.kept)

    def neutral_states(self, rtol: float = 1e-12) -> tuple[int, ...]:
        """Positions (indices into `kept`) whose column of ``A`` is zero to ``rtol·max|A|``:
        coordinates without restoring force. Concrete matrices only (not under ``jit``)."""
        a = np.asarray(self.matrix)
        if a.ndim != 2:
            raise ValueError("neutral_states needs one linearisation, not a batch "
                             f"(matrix shape {a.shape})")
        scale = np.max(np.abs(a))
        return tuple(i for i, k in enumerate(self.kept)
                     if k < self.n_dof and np.max(np.abs(a[:, i])) <= rtol * scale)

    def reduced(self, drop: tuple[int, ...] | None = None, rtol: float = 1e-12) -> Linearization:
        """The linearisation without the states `drop` (indices into `kept`; default
        :meth:`neutral_states`), each a structurally zero eigenvalue.

        Removing state ``j`` with a zero column leaves the spectrum of the rest unchanged
        (``A`` is block lower-triangular with ``j`` last). `removed` says which states went and
        why; under ``vmap`` pass `drop` explicitly (found on one member).

        **Arguments:**

        - `drop`: indices into `kept` (default: :meth:`neutral_states` with `rtol`).
        - `rtol`: see :meth:`neutral_states`.

        **Returns:**

        A :class:`Linearization` of the remaining states.
        """
        if drop is None:
            drop = self.neutral_states(rtol)
        drop = tuple(sorted(set(drop)))
        keep = np.array([i for i in range(len(self.kept)) if i not in drop], dtype=int)
        reason = ("position without restoring force: its column of A is zero, so its "
                  "eigenvalue is exactly 0 and the other eigenvalues do not depend on it")
        removed = self.removed + tuple((self.labels[i], reason) for i in drop)
        return Linearization(
            matrix=self.matrix[..., keep[:, None], keep[None, :]],
            equilibrium=self.equilibrium[..., keep], residual=self.residual[..., keep],
            mass=self.mass, zeta_jacobian=self.zeta_jacobian[..., keep, :],
            labels=tuple(self.labels[i] for i in keep), n_dof=self.n_dof,
            kept=tuple(self.kept[i] for i in keep), removed=removed)

    def explain(self) -> str:
        """One paragraph for a report: what the state is and what was removed, and why."""
        lines = [f"Linearised in the physical state (x, v, aux): {len(self.kept)} states."]
        for label, reason in self.removed:
            lines.append(f"Removed {label}: {reason}.")
        zj = np.max(np.abs(np.asarray(self.zeta_jacobian))) if self.zeta_jacobian.size else 0.0
        lines.append(f"max |∂f/∂ζ| = {zj:.3g} (0: the absements do not enter the linear "
                     "dynamics; their n integrators ζ̇ = x are not modes of the system).")
        return " ".join(lines)


def linearize(system, args=None, *, x=None, v=None, aux=None, zeta=None,
              t=0.0) -> Linearization:
    """Linearise a memjax system about the state ``(x, v, aux)`` (default: all zero).

    ``A = jax.jacfwd(f)(z*)`` with ``f`` the first-order vector field of the physical state
    (:func:`vector_field`; eq 58 for the integrated method, eq 22 for the classical one). Works
    under ``jit``/``vmap``/``grad`` over `args`.

    **Arguments:**

    - `system`: a :class:`memjax.IntegratedLagrangian` or :class:`memjax.ClassicalLagrangian`.
    - `args`: the system's ``args`` (parameters, road, ...).
    - `x`, `v`, `aux`: the equilibrium (e.g. from :func:`find_equilibrium`).
    - `zeta`: absements at the equilibrium (integrated method; default zero).
    - `t`: time of the evaluation (for a time-dependent system, a frozen-time linearisation).

    **Returns:**

    A :class:`Linearization` of all ``2 n_dof + n_aux`` states.
    """
    n, na = system.n_dof, system.n_aux
    x = jnp.zeros(n) if x is None else jnp.asarray(x, float)
    v = jnp.zeros_like(x) if v is None else jnp.asarray(v, float)
    aux = jnp.zeros(na, x.dtype) if aux is None else jnp.asarray(aux, float)
    integrated = isinstance(system, memjax.IntegratedLagrangian)
    zeta = jnp.zeros_like(x) if (zeta is None and integrated) else zeta
    t = jnp.asarray(t, x.dtype)
    z = jnp.concatenate([x, v, aux])
    f = lambda z_: vector_field(system, t, z_, args, zeta)  # noqa: E731
    residual, matrix = f(z), jax.jacfwd(f)(z)
    if integrated:
        zeta_jacobian = jax.jacfwd(lambda zt: vector_field(system, t, z, args, zt))(zeta)
    else:
        zeta_jacobian = jnp.zeros((z.shape[0], n), x.dtype)
    state = memjax.State(x=x, v=v, aux=aux, zeta=zeta if integrated else None)
    mass = system.mass_matrix(t, state, args)
    return Linearization(matrix=matrix, equilibrium=z, residual=residual, mass=mass,
                         zeta_jacobian=zeta_jacobian, labels=_state_labels(system), n_dof=n,
                         kept=tuple(range(z.shape[0])))


def find_equilibrium(system, args=None, *, x0=None, aux0=None, zeta=None, t=0.0,
                     rtol: float = 1e-12, atol: float = 1e-14, max_steps: int = 256):
    """A state at rest: ``(x*, aux*)`` with ``ẍ(x*, 0, aux*) = 0`` and ``aux_rate = 0``.

    Solved by Levenberg-Marquardt (optimistix) as a least-squares root, because coordinates
    without restoring force make the Jacobian singular (any value of them is an equilibrium;
    the solver keeps them at their start value). Differentiable by implicit differentiation.

    **Arguments:**

    - `system`, `args`, `zeta`, `t`: as :func:`linearize`.
    - `x0`, `aux0`: starting point (default zero).
    - `rtol`, `atol`, `max_steps`: of the solver.

    **Returns:**

    ``(x*, aux*)``.
    """
    n, na = system.n_dof, system.n_aux
    x0 = jnp.zeros(n) if x0 is None else jnp.asarray(x0, float)
    aux0 = jnp.zeros(na, x0.dtype) if aux0 is None else jnp.asarray(aux0, float)

    def residual(y, args_):
        xs, auxs = y
        f = vector_field(system, t, jnp.concatenate([xs, jnp.zeros_like(xs), auxs]), args_,
                         zeta)
        return f[n:]

    sol = optx.root_find(residual, optx.LevenbergMarquardt(rtol=rtol, atol=atol), (x0, aux0),
                         args, max_steps=max_steps, throw=False)
    return sol.value
