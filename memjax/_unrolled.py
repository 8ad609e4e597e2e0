"""An explicit Runge-Kutta step with its stages unrolled: diffrax's tableau, straight-line code.

diffrax evaluates the stages of a Runge-Kutta step in a loop (``equinox.internal.while_loop``
over the stage index) that writes each stage into a buffer of all stages and reads the whole
buffer back to form the next stage's input: what makes the step differentiable and compact to
compile. When the state holds a large batch in lockstep (:func:`memjax.simulate_batch`), that
buffer traffic, not the arithmetic, sets the cost: measured on the shimmy model with 1,024
members on one CPU core, 430 ns per member and vector-field evaluation with diffrax's ``Tsit5``
against about 125 ns for the vector field alone in a loop.

:class:`Unrolled` wraps any explicit diffrax Runge-Kutta solver and unrolls its tableau into
straight-line code, so that XLA fuses each stage's combination into the vector field. It is the
same method (same tableau, same dense output, first-same-as-last reuse), only compiled
differently; it is a diffrax solver and goes through ``diffrax.diffeqsolve`` with its step
size controllers, saving and adjoints.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
from jax import lax


def _combine(y0, coeffs, ks):
    """``y0 + Σ_j coeffs[j] ks[j]`` over PyTrees, skipping zero coefficients."""
    terms = [(float(c), k) for c, k in zip(coeffs, ks) if float(c) != 0.0]

    def leaf(y, *kl):
        out = y
        for (c, _), k in zip(terms, kl):
            out = out + c * k
        return out

    return jax.tree_util.tree_map(leaf, y0, *[k for _, k in terms])


class Unrolled(diffrax.AbstractSolver):
    """``solver`` (an explicit diffrax Runge-Kutta method, default ``Tsit5``) with its stages
    unrolled.

    **Arguments:**

    - `solver`: a ``diffrax.AbstractERK`` such as ``diffrax.Tsit5()``, ``diffrax.Dopri5()``,
      ``diffrax.Heun()``.
    """

    solver: diffrax.AbstractERK = diffrax.Tsit5()
    term_structure: ClassVar = diffrax.AbstractTerm

    def __check_init__(self):
        if not isinstance(self.solver, diffrax.AbstractERK):
            raise ValueError(f"solver must be an explicit diffrax Runge-Kutta solver "
                             f"(diffrax.AbstractERK), got {type(self.solver).__name__}")

    @property
    def interpolation_cls(self) -> Callable:  # type: ignore[override]
        return self.solver.interpolation_cls

    def order(self, terms):
        return self.solver.order(terms)

    def error_order(self, terms):
        return self.solver.error_order(terms)

    def init(self, terms, t0, t1, y0, args):
        return terms.vf(t0, y0, args) if self.solver.tableau.fsal else None

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        tab = self.solver.tableau
        h = t1 - t0
        if tab.fsal:
            # After a jump in the vector field the stored last stage is stale.
            f0 = lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: solver_state)
        else:
            f0 = terms.vf(t0, y0, args)
        ks = [jax.tree_util.tree_map(lambda f: f * h, f0)]
        f_last = f0
        y_last = y0
        for c, a in zip(tab.c, tab.a_lower):
            y_last = _combine(y0, a, ks)
            f_last = terms.vf(t0 + float(c) * h, y_last, args)
            ks.append(jax.tree_util.tree_map(lambda f: f * h, f_last))
        y1 = y_last if tab.ssal else _combine(y0, tab.b_sol, ks)
        y_error = _combine(jax.tree_util.tree_map(jnp.zeros_like, y0), tab.b_error, ks)
        k = jax.tree_util.tree_map(lambda *kl: jnp.stack(kl), *ks)
        dense_info = dict(y0=y0, y1=y1, k=k)
        new_state = f_last if tab.fsal else None
        return y1, y_error, dense_info, new_state, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
