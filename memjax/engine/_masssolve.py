"""The mass-matrix solve ``M y = b`` of the equations of motion, with a derivative that reuses
its factor.

Both methods solve a system with the generalised mass matrix at every evaluation of the vector
field: ``M v = Π − h`` for the velocities of the momentum formulation of the integrated method
(docs/paper.md §1), ``M ẍ = Q − h`` for the accelerations (paper eqs 22, 58). ``M`` depends on
the state and the parameters, so every derivative of a run goes through the solve.
Differentiated as it is computed, the solve carries each tangent through the Cholesky
factorisation itself: the derivative of every pivot, square root and division of the factor,
once per tangent. The derivative of the solution needs none of that: from ``M y = b``,

    dy = M⁻¹ (db − dM y),

two triangular solves with the factor already computed for ``y``, per tangent. That is the
rule of :func:`mass_solver` (a ``jax.custom_jvp``; it is linear in ``(dM, db)``, so JAX
transposes it for reverse mode: ``b̄ = M⁻¹ ȳ``, ``M̄ = −b̄ yᵀ`` on the pattern of ``M``).
``memjax.elementwise_batch`` keeps the rule when it evaluates a vector field over a batch,
so the lockstep loop of ``memjax.simulate_batch`` uses it as well.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.custom_derivatives import SymbolicZero

from ._structure import MassStructure, structured_cholesky, structured_substitute


def _dense_factor(mass, pivot_tol):
    """Dense Cholesky factor of ``M`` (lower), the identity where ``M`` is not positive
    definite to `pivot_tol` (so that a solve with it is finite), and whether it is."""
    chol = jnp.linalg.cholesky(mass)
    diag = jnp.diagonal(chol)
    scale = jnp.max(jnp.abs(jnp.diagonal(mass)))
    ok = jnp.all(jnp.isfinite(chol)) & (jnp.min(diag) ** 2 > pivot_tol * scale)
    return jnp.where(ok, chol, jnp.eye(mass.shape[0], dtype=mass.dtype)), ok


def _dense_substitute(chol, rhs):
    return jax.scipy.linalg.cho_solve((chol, True), rhs)


def _structured_matvec(structure: MassStructure, mass, y):
    """``M y`` over the non-zero pattern of ``M`` only."""
    n = structure.n
    return jnp.stack([sum((mass[i, j] * y[j] for j in range(n) if structure.pattern[i][j]), 0.0)
                      for i in range(n)])


@functools.cache
def mass_solver(structure: MassStructure | None, pivot_tol: float):
    """``solve(mass, rhs) -> (y, ok)``: ``y`` solves ``M y = rhs`` by Cholesky (unrolled over
    the fill pattern of `structure`, or dense if it is ``None``), ``ok`` says whether ``M`` is
    positive definite to `pivot_tol` (a system's ``pivot_tol``), and ``y = 0``
    where it is not.

    Its derivative is ``dy = M⁻¹ (db − dM y)`` with the factor of the solve (module
    docstring), zero where ``ok`` is false (``y`` is the constant 0 there). The result is the
    same function as the solve differentiated through its factorisation, to rounding.
    """
    if structure is None:
        def factor(mass):
            chol, ok = _dense_factor(mass, pivot_tol)
            return (chol,), ok

        def substitute(f, rhs):
            return _dense_substitute(f[0], rhs)

        def matvec(mass, y):
            return mass @ y
    else:
        def factor(mass):
            chol, ok = structured_cholesky(structure, mass, pivot_tol)
            return (chol,), ok

        def substitute(f, rhs):
            return structured_substitute(structure, f[0], rhs)

        def matvec(mass, y):
            return _structured_matvec(structure, mass, y)

    def solve_with(f, ok, rhs):
        # A failed factorisation gives y = 0: the right-hand side is zeroed, not y (a mask on
        # y makes every fused kernel that reads y recompute the pivot checks behind `ok`).
        # The mask reads `ok` through a division (1 where it holds, else 0): XLA's CPU
        # fusion copies cheap producers such as the pivot checks into every kernel that
        # reads them, but computes a division that several kernels read once, so the checks
        # are evaluated once rather than in each kernel of the substitutions and of their
        # derivatives.
        gate = 1.0 / jnp.where(ok, 1.0, jnp.inf)
        return substitute(f, jnp.where(gate > 0.0, rhs, 0.0))

    @jax.custom_jvp
    def solve(mass, rhs):
        f, ok = factor(mass)
        return solve_with(f, ok, rhs), ok

    def solve_jvp(primals, tangents):
        mass, rhs = primals
        dmass, drhs = tangents
        f, ok = factor(mass)
        y = solve_with(f, ok, rhs)
        # M dy = db − dM y, without the terms of a symbolic zero; where ok is false, y = 0
        # and the masked right-hand side gives dy = 0.
        db = jnp.zeros_like(y) if isinstance(drhs, SymbolicZero) else drhs
        if not isinstance(dmass, SymbolicZero):
            db = db - matvec(dmass, y)
        dy = solve_with(f, ok, db)
        return (y, ok), (dy, np.zeros(jnp.shape(ok), jax.dtypes.float0))

    solve.defjvp(solve_jvp, symbolic_zeros=True)

    return solve
