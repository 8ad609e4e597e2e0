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


def unrolled_stages(tableau, fn, t0, t1, y0, f0, aux0=None):
    """The stages of one explicit Runge-Kutta step as straight-line code.

    `fn(t, y) -> (ẏ, aux)` is evaluated at every stage after the first (whose value at `y0`
    is `f0`, `aux0`). Returns ``(y1, y_error, dense_info, (f, aux) of the last stage)``; with a
    first-same-as-last tableau the last stage is at ``(t1, y1)``.
    """
    h = t1 - t0
    ks = [jax.tree_util.tree_map(lambda f: f * h, f0)]
    y_stage, last = y0, (f0, aux0)
    for c, a in zip(tableau.c, tableau.a_lower):
        y_stage = _combine(y0, a, ks)
        last = fn(t0 + float(c) * h, y_stage)
        ks.append(jax.tree_util.tree_map(lambda f: f * h, last[0]))
    y1 = y_stage if tableau.ssal else _combine(y0, tableau.b_sol, ks)
    y_error = _combine(jax.tree_util.tree_map(jnp.zeros_like, y0), tableau.b_error, ks)
    dense_info = dict(y0=y0, y1=y1, k=jax.tree_util.tree_map(lambda *kl: jnp.stack(kl), *ks))
    return y1, y_error, dense_info, last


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
        if tab.fsal:
            # After a jump in the vector field the stored last stage is stale.
            f0 = lax.cond(made_jump, lambda: terms.vf(t0, y0, args), lambda: solver_state)
        else:
            f0 = terms.vf(t0, y0, args)
        y1, y_error, dense_info, (f_last, _) = unrolled_stages(
            tab, lambda t, y: (terms.vf(t, y, args), None), t0, t1, y0, f0)
        new_state = f_last if tab.fsal else None
        return y1, y_error, dense_info, new_state, diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
