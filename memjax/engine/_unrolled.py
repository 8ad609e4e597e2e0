"""An explicit Runge-Kutta step with its stages unrolled: diffrax's tableau, straight-line code.

diffrax evaluates the stages of a Runge-Kutta step in a loop (``equinox.internal.while_loop``
over the stage index) that writes each stage into a buffer of all stages and reads the whole
buffer back to form the next stage's input: what makes the step differentiable and compact to
compile. When the state holds a large batch in lockstep (:func:`memjax.simulate_batch`), that
buffer traffic, not the arithmetic, sets the cost (docs/performance.md).

:class:`Unrolled` wraps any explicit diffrax Runge-Kutta solver and unrolls its tableau into
straight-line code, so that XLA fuses each stage's combination into the vector field. It is the
same method (same tableau, same dense output, first-same-as-last reuse), only compiled
differently; it is a diffrax solver and goes through ``diffrax.diffeqsolve`` with its step
size controllers, saving and adjoints.

:func:`rolled_stages` is the other way round: a loop over the stages with a plain buffer, whose
reverse-mode program holds the vector field's adjoint once instead of once per stage (it
compiles faster and runs slower).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax


def _combine(y0, coeffs, ks, scale=None):
    """``y0 + Σ_j (coeffs[j] scale) ks[j]`` over PyTrees (`scale` a scalar, default 1),
    skipping zero coefficients."""
    terms = [(float(c), k) for c, k in zip(coeffs, ks) if float(c) != 0.0]

    def leaf(y, *kl):
        out = y
        for (c, _), k in zip(terms, kl):
            out = out + (c if scale is None else c * scale) * k
        return out

    return jax.tree_util.tree_map(leaf, y0, *[k for _, k in terms])


def materialized(tree, pred):
    """`tree` unchanged, computed once into memory before its readers run (on a CPU).

    XLA's CPU fusion copies cheap element-wise producers into every fused kernel that reads
    them, and ``lax.optimization_barrier`` is removed before fusion there. A Runge-Kutta
    stage input (``y0 + h Σ a_j f_j``, a few multiply-adds per element) is read by tens of
    kernels of a large vector field, each of which would recompute the whole combination. The
    output of a conditional is a buffer, so XLA computes it once. `pred` is a traced scalar
    that is always true (e.g. that the step end is after its start: one that XLA can fold
    removes the conditional again), so the other branch never runs. On other platforms
    `tree` is returned as it is (a conditional there may wait for its predicate on the host).
    """

    def cpu(tree):
        return lax.cond(pred, lambda y: y,
                        lambda y: jax.tree_util.tree_map(lambda a: jnp.full_like(a, jnp.nan), y),
                        tree)

    return lax.platform_dependent(tree, cpu=cpu, default=lambda y: y)


def unrolled_stages(tableau, fn, t0, t1, y0, f0, aux0=None, materialize=False):
    """The stages of one explicit Runge-Kutta step as straight-line code.

    `fn(t, y) -> (ẏ, aux)` is evaluated at every stage after the first (whose value at `y0`
    is `f0`, `aux0`). Returns ``(y1, y_error, dense_info, (f, aux) of the last stage)``; with a
    first-same-as-last tableau the last stage is at ``(t1, y1)``. `materialize`: compute each
    stage input once before the vector field reads it (see :func:`materialized`), for
    traced step times that are the same for the whole batch, as in
    :func:`memjax.simulate_batch` (batched step times would make the conditional a select of
    both branches).
    """
    h = t1 - t0
    fs = [f0]
    y_stage, last = y0, (f0, aux0)
    for c, a in zip(tableau.c, tableau.a_lower):
        # y0 + Σ (a_j h) f_j: the step length goes into the scalar coefficients, so that the
        # increments k_j = h f_j are not formed (and copied into every reader) for this.
        y_stage = _combine(y0, a, fs, h)
        if materialize:
            y_stage = materialized(y_stage, h > 0)
        last = fn(t0 + float(c) * h, y_stage)
        fs.append(last[0])
    y1 = y_stage if tableau.ssal else _combine(y0, tableau.b_sol, fs, h)
    y_error = _combine(jax.tree_util.tree_map(jnp.zeros_like, y0), tableau.b_error, fs, h)
    ks = [jax.tree_util.tree_map(lambda f: f * h, f) for f in fs]
    dense_info = dict(y0=y0, y1=y1, k=jax.tree_util.tree_map(lambda *kl: jnp.stack(kl), *ks))
    return y1, y_error, dense_info, last


def rolled_stages(tableau, fn, t0, t1, y0, f0, aux0=None):
    """The stages of one explicit Runge-Kutta step as a loop over the stages, with the same
    arguments and results as :func:`unrolled_stages` (without the error estimate, ``None``).

    The stage increments go into a buffer ``(stages, ...)`` and each stage's input is the
    tableau row times the buffer. Slower than straight-line code, but a reverse-mode program
    holds one copy of the vector field's adjoint instead of one per stage, so it compiles
    faster (and runs slower; docs/performance.md).
    """
    h = t1 - t0
    stages = len(tableau.c) + 1
    a = np.zeros((stages, stages))
    for i, row in enumerate(tableau.a_lower):
        a[i + 1, : len(row)] = np.asarray(row)
    a = jnp.asarray(a)
    c = jnp.asarray(np.concatenate([[0.0], np.asarray(tableau.c)]))
    ks = jax.tree_util.tree_map(
        lambda f: jnp.zeros((stages,) + f.shape, f.dtype).at[0].set(f * h), f0)

    def stage(i, carry):
        ks, _ = carry
        y_stage = jax.tree_util.tree_map(lambda y, k: y + jnp.tensordot(a[i], k, axes=1), y0, ks)
        f, aux = fn(t0 + c[i] * h, y_stage)
        return jax.tree_util.tree_map(lambda k, f_: k.at[i].set(f_ * h), ks, f), (f, aux)

    ks, last = lax.fori_loop(1, stages, stage, (ks, (f0, aux0)))
    b = jnp.asarray(np.asarray(tableau.b_sol))
    y1 = jax.tree_util.tree_map(lambda y, k: y + jnp.tensordot(b, k, axes=1), y0, ks)
    return y1, None, dict(y0=y0, y1=y1, k=ks), last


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
