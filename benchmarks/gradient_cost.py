"""The cost of derivatives on the shimmy pulse, for ``benchmarks/run.py``: the reverse-mode
gradient and the forward-mode Jacobian of the RMS body acceleration with respect to the
mem-inerter geometry (D, P_h, r_h), over the time of the forward run, through the lockstep batch
(``memjax.simulate_batch``) and through ``jax.vmap(memjax.simulate)``; and the cost of one
evaluation of the lockstep loop's batched vector field, of its VJP and of its JVP."""

from __future__ import annotations

import diffrax
import equinox as eqx
import fast_path as fp
import jax
import jax.numpy as jnp
import numpy as np
from timing import compiled, max_rel, timed

import memjax
from memjax.models.shimmy import (
    COORDINATES,
    ShimmyParams,
    initial_state,
    integrated_system,
    pulse_road,
)

ZB = COORDINATES.index("z_b")


def _rms_ba(geometry, m_b, theta0, adjoint=None):
    """RMS body acceleration of one fast-path pulse run as a function of (D, P_h, r_h)."""
    p = ShimmyParams()
    p = eqx.tree_at(lambda q: (q.m_b, q.theta1_0, q.theta2_0, q.meminerter.D, q.meminerter.P_h,
                               q.meminerter.r_h), p,
                    (m_b, theta0, theta0, geometry[0], geometry[1], geometry[2]))
    road = pulse_road(p)
    sol = memjax.simulate(integrated_system(), initial_state(p), (p, road), t1=fp.T1,
                          ts=fp.save_times(), save_fn=_ba_signal, adjoint=adjoint,
                          **fp.solve_options("fast"))
    return memjax.masked_rms(sol.saved, sol.valid)


def _ba_signal(t, state, args):
    return integrated_system().accelerations(t, state, args)[ZB]


def _time_derivatives(out: dict, forward, grad, jacfwd, args, repeats: int) -> dict:
    """Compile (ahead of time) and time the forward run (values ``(B,)``), the reverse-mode
    ``value_and_grad`` (gradients ``(B, 3)``) and the forward-mode Jacobian ``(B, 3)``; add
    the figures to `out`. Returns `out` and the gradients."""
    f_exe, out["compile_s_forward"] = compiled(forward, *args)
    g_exe, out["compile_s_grad"] = compiled(grad, *args)
    j_exe, out["compile_s_jacfwd"] = compiled(jacfwd, *args)
    # Compiled ahead of time: timed runs without warm-up (the runs take seconds).
    t_f, value = timed(f_exe, *args, repeats=repeats, warmup=False)
    t_g, (_, g) = timed(g_exe, *args, repeats=repeats, warmup=False)
    t_j, jf = timed(j_exe, *args, repeats=repeats, warmup=False)
    out.update(forward_s=t_f, grad_s=t_g, jacfwd_s=t_j, grad_over_forward=t_g / t_f,
               jacfwd_over_forward=t_j / t_f,
               grad_vs_jacfwd_max_rel_diff=max_rel(g[0], jf[0]),
               example_value=float(value[0]), example_grad=np.asarray(g[0]).tolist())
    return out, g


def _derivative_inputs(size: int):
    """``(geometry, m_b, theta0)`` of the derivative measurements: the nominal mem-inerter
    geometry (D, P_h, r_h) for each of `size` members of the sweep grid, ``(size, 3)``."""
    m_b, theta0 = fp.sweep_grid(size)
    mi = ShimmyParams().meminerter
    return jnp.broadcast_to(jnp.stack([mi.D, mi.P_h, mi.r_h]), (size, 3)), m_b, theta0


def _batch_params_geometry(geometry, m_b, theta0):
    p = fp.batch_params(m_b, theta0)
    return eqx.tree_at(lambda q: (q.meminerter.D, q.meminerter.P_h, q.meminerter.r_h), p,
                       (geometry[:, 0], geometry[:, 1], geometry[:, 2]))


def _rms_ba_lockstep(geometry, m_b, theta0, checkpoint=True):
    """RMS body acceleration ``(B,)`` of a lockstep batch of fast-path pulse runs: the mean of
    its square folded in inside the loop (``memjax.Mean``)."""
    sol = fp.pulse_batch(_batch_params_geometry(geometry, m_b, theta0),
                         save_fn=lambda t, s, a: _ba_signal(t, s, a) ** 2,
                         reduction=memjax.Mean(), checkpoint=checkpoint)
    return jnp.sqrt(sol.saved)


def derivatives_lockstep(size: int, repeats: int) -> dict:
    """Forward, reverse-mode gradient and forward-mode Jacobian of the RMS body acceleration
    with respect to (D, P_h, r_h) of every member of a lockstep batch. Members are
    independent, so the gradient of the batch sum is every member's gradient."""
    geometry, m_b, theta0 = _derivative_inputs(size)
    forward = jax.jit(_rms_ba_lockstep)
    grad = jax.jit(jax.value_and_grad(lambda g, m, th: jnp.sum(_rms_ba_lockstep(g, m, th))))

    # jacfwd over the 3 geometry parameters, the same for every member: one tangent each.
    def jac(g, m, th):
        def of(g3):
            return _rms_ba_lockstep(jnp.broadcast_to(g3, (size, 3)), m, th)
        return jax.jacfwd(of)(g[0])

    jacfwd = jax.jit(jac)
    # The other end of the store-or-recompute choice: every residual of every step stored
    # (memory grows with steps x batch), none recomputed.
    grad_stored = jax.jit(jax.value_and_grad(
        lambda g, m, th: jnp.sum(_rms_ba_lockstep(g, m, th, checkpoint=False))))
    out = {"batch": size, "layout": "lockstep (memjax.simulate_batch)",
           "scalar": "RMS body acceleration over the 5 s pulse (fast path)",
           "wrt": ["meminerter.D", "meminerter.P_h", "meminerter.r_h"],
           "reverse_adjoint": "simulate_batch(checkpoint=True): every step start stored, "
                              "each step recomputed once; in reverse mode the stages run as "
                              "a loop (unroll=None)",
           "forward_adjoint": "jax.jacfwd through the lockstep loop (stages unrolled)",
           "forward_run": "the stages unrolled (the fastest forward run)"}
    args = (geometry, m_b, theta0)
    out, g = _time_derivatives(out, forward, grad, jacfwd, args, repeats)
    exe, out["compile_s_grad_no_checkpoint"] = compiled(grad_stored, *args)
    t, (_, g_stored) = timed(exe, *args, repeats=repeats, warmup=False)
    out.update(grad_no_checkpoint_s=t, grad_no_checkpoint_over_forward=t / out["forward_s"],
               grad_no_checkpoint_max_rel_diff=max_rel(g_stored, g))
    return out


def derivatives(size: int, repeats: int) -> dict:
    geometry, m_b, theta0 = _derivative_inputs(size)
    # Unsharded: a small batch, and jacfwd's tangent batch partitioned badly over devices.
    # Reverse mode stores the solver state at every step (a few kB per run) instead of the
    # default recursive checkpointing, which recomputes steps: measured 5.7 -> 4.0 x forward.
    steps = fp.solve_options("fast")["steps"]
    adjoint = diffrax.RecursiveCheckpointAdjoint(checkpoints=steps + 1)
    forward = jax.jit(jax.vmap(_rms_ba))
    grad = jax.jit(jax.vmap(jax.value_and_grad(lambda g, m, th: _rms_ba(g, m, th, adjoint))))
    jacfwd = jax.jit(jax.vmap(jax.jacfwd(
        lambda g, m, th: _rms_ba(g, m, th, adjoint=diffrax.ForwardMode()))))
    out = {"batch": size, "scalar": "RMS body acceleration over the 5 s pulse (fast path)",
           "wrt": ["meminerter.D", "meminerter.P_h", "meminerter.r_h"],
           "reverse_adjoint": f"RecursiveCheckpointAdjoint(checkpoints={steps + 1})",
           "forward_adjoint": "ForwardMode"}
    return _time_derivatives(out, forward, grad, jacfwd, (geometry, m_b, theta0), repeats)[0]


def vector_field_cost(size: int, evaluations: int = 2000, repeats: int = 5) -> dict:
    """The cost of one evaluation of the batched vector field of ``memjax.simulate_batch``
    (the shimmy pulse, `size` members in the trailing-batch layout), of its VJP (with respect
    to the state and the mem-inerter geometry D, P_h, r_h: what each Runge-Kutta stage of the
    reverse-mode gradient needs) and of its JVP along 3 tangents (what ``jax.jacfwd`` over the
    geometry needs), each from a loop of `evaluations` evaluations in one compiled program.

    A reverse-mode gradient of a run evaluates the VJP once per vector-field evaluation of the
    forward run (with every residual stored; once more the vector field with checkpointing),
    so ``vjp_over_eval`` is about the least ``grad_over_forward`` that any store-or-recompute
    scheme reaches through this vector field on this machine. Uses memjax's internal
    element-wise batching (``memjax.elementwise_batch``), the layout the lockstep loop uses.
    """

    geometry, m_b, theta0 = _derivative_inputs(size)
    params = _batch_params_geometry(geometry, m_b, theta0)
    args = (params, jax.vmap(pulse_road)(params))
    system = integrated_system()
    t0 = jnp.asarray(0.0)
    y0 = jax.vmap(lambda s, a: system.to_ode(t0, s, a, "momentum"))(
        jax.vmap(initial_state)(params), args)
    def rhs(t, y, a):
        return system.rhs_and_state(t, y, a, "momentum")[:1]

    def first_member(tree):
        return jax.tree_util.tree_map(lambda a: jax.ShapeDtypeStruct(a.shape[1:], a.dtype), tree)

    def to_trailing(tree):
        return jax.tree_util.tree_map(lambda a: jnp.moveaxis(a, 0, -1), tree)

    batched = memjax.elementwise_batch(rhs, jax.ShapeDtypeStruct((), t0.dtype),
                                       first_member(y0), first_member(args))
    y_t, args_t, g_t = to_trailing(y0), to_trailing(args), geometry.T

    def f(t, y, g, a):
        p, road = a
        p = eqx.tree_at(lambda q: (q.meminerter.D, q.meminerter.P_h, q.meminerter.r_h), p,
                        (g[0], g[1], g[2]))
        return batched(size, t, y, (p, road))[0]

    def nudge(a, b):  # a loop-carried dependence, so that no evaluation can be hoisted
        return jax.tree_util.tree_map(lambda u, v: u + 1e-12 * v, a, b)

    def time_of(i):
        return 0.1 + i * 1e-6

    # The parameters are arguments of each program (as in the lockstep loop), not constants
    # that XLA could fold into it.
    @jax.jit
    def evals(y, g, a):
        return jax.lax.fori_loop(0, evaluations, lambda i, y: nudge(y, f(time_of(i), y, g, a)),
                                 y)

    @jax.jit
    def vjps(y, g, a):
        def body(i, c):
            y, ct, ct_g = c
            out, vjp = jax.vjp(lambda y_, g_: f(time_of(i), y_, g_, a), y, g)
            dy, dg = vjp(ct)
            return nudge(y, out), nudge(ct, dy), ct_g + 1e-12 * dg
        ct0 = jax.tree_util.tree_map(jnp.ones_like, y)
        return jax.lax.fori_loop(0, evaluations, body, (y, ct0, jnp.zeros_like(g)))

    @jax.jit
    def jvps(y, g, a):
        def body(i, c):
            y, tangents = c
            out, dout = jax.vmap(
                lambda ty: jax.jvp(lambda y_: f(time_of(i), y_, g, a), (y,), (ty,)),
                out_axes=(None, 0))(tangents)
            return nudge(y, out), jax.vmap(nudge)(tangents, dout)
        tangents = jax.tree_util.tree_map(lambda u: jnp.ones((3,) + u.shape, u.dtype), y)
        return jax.lax.fori_loop(0, evaluations, body, (y, tangents))

    programs = {name: compiled(fn, y_t, g_t, args_t)[0]
                for name, fn in (("eval", evals), ("vjp", vjps), ("jvp3", jvps))}
    # Alternating runs, the best of each: the shared machine's speed drifts within seconds.
    seconds = {name: float("inf") for name in programs}
    for _ in range(repeats):
        for name, exe in programs.items():
            seconds[name] = min(seconds[name],
                                timed(exe, y_t, g_t, args_t, repeats=1)[0] / evaluations)
    return {"batch": size, "evaluations": evaluations,
            "eval_us": seconds["eval"] * 1e6, "vjp_us": seconds["vjp"] * 1e6,
            "jvp3_us": seconds["jvp3"] * 1e6,
            "vjp_over_eval": seconds["vjp"] / seconds["eval"],
            "jvp3_over_eval": seconds["jvp3"] / seconds["eval"]}
