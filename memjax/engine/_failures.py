"""The conditions that end a run, in one place for :func:`memjax.simulate` and
:func:`memjax.simulate_batch`.

A run leaves the domain where its model is valid when its state becomes non-finite, a named
constraint ``g(t, state, args) <= 0`` holds (a mem-inerter's usable stroke, say) or the mass
matrix is no longer positive definite. The order of the conditions is their priority when
several hold at once: the first one names the cause (the status code).

- A non-finite state comes first: every other condition evaluated at a NaN state is
  meaningless (``g(NaN) > 0`` is false, so a NaN state would otherwise read as a violated
  constraint).
- A named constraint comes next: it is the most specific cause of a singular mass matrix
  (a mem-inerter's inertance vanishes exactly where its stroke constraint fails).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._status import Status
from ._system import AbstractLagrangianSystem, IntegratedLagrangian


def failure_conditions(system: AbstractLagrangianSystem, t, y, state, mass_ok, args):
    """The conditions that end a run, as a boolean vector in order of priority (non-finite
    state, each named constraint, mass matrix), at ODE state `y` with physical `state`, given
    whether the mass matrix there factored (`mass_ok`)."""
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(leaf))
                                for leaf in jax.tree_util.tree_leaves(y)]))
    constraints = [~(g(t, state, args) > 0) for _, g in system.constraints]
    return jnp.stack([~finite] + constraints + [~mass_ok])


def failures_at(system: AbstractLagrangianSystem, formulation: str, from_ode, t, y, args,
                converted=None):
    """:func:`failure_conditions` at ODE state ``(t, y)``, converting it with `from_ode`
    (``system.from_ode`` for this `formulation`) unless `converted`, its result
    ``(state, ok)``, is given."""
    state, ok = from_ode(t, y, args) if converted is None else converted
    # At the momentum level the velocity solve already factors M; otherwise factor it here.
    if not (isinstance(system, IntegratedLagrangian) and formulation == "momentum"):
        ok = system.mass_matrix_ok(t, state, args)
    return failure_conditions(system, t, y, state, ok, args)


def failure_codes(system: AbstractLagrangianSystem):
    """The status code of each condition of :func:`failure_conditions`, in its order."""
    return jnp.array([Status.NONFINITE]
                     + [Status.constraint(i) for i in range(len(system.constraints))]
                     + [Status.MASS_MATRIX])


def first_failure_code(system: AbstractLagrangianSystem, conditions):
    """The status code of the first condition that holds (`conditions` along axis 0)."""
    return failure_codes(system)[jnp.argmax(conditions, axis=0)]
