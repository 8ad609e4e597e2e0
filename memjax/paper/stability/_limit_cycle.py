"""Time simulation of straight running beside the linear prediction: decay below the critical
speed, growth towards a limit cycle above it, and the limit-cycle amplitude."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from memjax.models import shimmy

from ._shimmy import StraightRoad


def straight_running(params: shimmy.ShimmyParams, *, t1: float, theta0=1e-3,
                     save_dt: float = 2e-3, method: str = "integrated",
                     save_from: float = 0.0):
    """Simulate straight running on a flat road from a small steering disturbance.

    Both wheels start steered by `theta0` [rad] (the in-phase disturbance a steering linkage
    transmits), everything else at rest; ``params.v`` is the speed. Works under ``jax.vmap``
    over `params` and `theta0`.

    **Arguments:**

    - `params`: :class:`memjax.models.shimmy.ShimmyParams`.
    - `t1`: length [s]; `save_dt`: save interval [s] (both concrete).
    - `save_from`: the first save time [s] (concrete): the save times are those of the grid
      ``0, save_dt, ..., t1`` from `save_from` on. A long run whose end alone is wanted saves
      only that.
    - `theta0`: initial steer angle of both wheels [rad].
    - `method`: ``"integrated"`` or ``"classical"``.

    **Returns:**

    ``(ts, theta1, status)``: save times, the left wheel's shimmy angle [rad], run status
    (0 = success).
    """
    theta0 = jnp.asarray(theta0, float)
    p = eqx.tree_at(lambda q: (q.theta1_0, q.theta2_0, q.theta3_0), params,
                    (theta0, theta0, jnp.zeros_like(theta0)))
    grid = np.linspace(0.0, t1, int(round(t1 / save_dt)) + 1)
    ts = jnp.asarray(grid[grid >= save_from])
    sol = shimmy.simulate_shimmy(p, StraightRoad(speed=p.v), method=method, t1=t1, ts=ts,
                                 max_steps=2_000_000)
    return ts, sol.state.x[..., 0], sol.status


@eqx.filter_jit
def _straight_sharded(params, theta0, t1, save_dt, method, save_from, mesh):
    """`straight_running` over a batch whose leading axis is split evenly over the devices of
    `mesh`: each device runs its own part under ``jax.vmap`` in its own loop (no exchange
    between the devices), and the program is compiled once for all of them."""
    dynamic, static = eqx.partition(params, eqx.is_array)

    def local(dynamic, theta0):
        return jax.vmap(lambda p, th: straight_running(
            p, t1=t1, theta0=th, save_dt=save_dt, method=method, save_from=save_from)
        )(eqx.combine(dynamic, static), theta0)

    split = PartitionSpec("runs")
    return jax.shard_map(local, mesh=mesh, in_specs=(split, split), out_specs=split,
                         check_vma=False)(dynamic, theta0)


def _peaks(y):
    y = np.asarray(y)
    i = np.nonzero((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    return i


def growth_and_frequency(ts, theta, t_from: float, t_to: float) -> tuple[float, float]:
    """Exponential rate [1/s] and frequency [Hz] of an oscillation in a window (concrete).

    The rate is the least-squares slope of ``log`` of the successive maxima of ``|θ|``'s
    positive peaks, the frequency the inverse mean spacing of those peaks: the ``Re λ`` and
    ``Im λ/2π`` a linear mode predicts.

    **Returns:**

    ``(rate, frequency)``.
    """
    ts, theta = np.asarray(ts), np.asarray(theta)
    sel = (ts >= t_from) & (ts <= t_to)
    t, y = ts[sel], theta[sel]
    i = _peaks(y)
    i = i[y[i] > 0]
    if len(i) < 3:
        return float("nan"), float("nan")
    # A parabola through each peak and its neighbours puts the peak between save times.
    ym, y0, yp = y[i - 1], y[i], y[i + 1]
    den = ym - 2 * y0 + yp
    off = np.where(den != 0, 0.5 * (ym - yp) / np.where(den != 0, den, 1.0), 0.0)
    dt = t[1] - t[0]
    tp, yp_ = t[i] + off * dt, y0 - 0.25 * (ym - yp) * off
    rate = np.polyfit(tp, np.log(yp_), 1)[0]
    return float(rate), float(1.0 / np.mean(np.diff(tp)))


def limit_cycle_amplitudes(params: shimmy.ShimmyParams, speeds, *, t1: float = 40.0,
                           theta0=1e-3, window: float = 4.0, save_dt: float = 2e-3,
                           method: str = "integrated") -> dict:
    """Limit-cycle amplitude of the shimmy angle over speeds, from long simulations (one
    program, compiled once, the runs split evenly over the devices, each device running its
    part in its own loop).

    The amplitude is half the peak-to-peak value of ``θ1`` over the last `window` seconds; a
    run that is still growing or decaying there is flagged by the ratio of the first and
    second half of the window. Start below the critical speed with a large `theta0` to look
    for a bistable range (a subcritical bifurcation keeps a large cycle where small
    disturbances decay).

    **Arguments:**

    - `params`: base parameters; `speeds`: [m/s] (concrete, shape ``(S,)``).
    - `t1`, `save_dt`: run length and save interval [s]; `window`: the evaluation window [s].
    - `theta0`: initial steer of both wheels [rad] (scalar or one per speed).
    - `method`: ``"integrated"`` or ``"classical"``.

    **Returns:**

    ``{"speed", "amplitude", "settled" (|1 − ratio| < 2 %), "status", "ts", "theta1"}`` as numpy
    arrays; ``ts`` and ``theta1`` cover the last `window` only (the part that is saved).
    """
    speeds = np.asarray(speeds, float)
    theta0 = np.broadcast_to(np.asarray(theta0, float), speeds.shape)
    batch, start, mesh = _placed(params, speeds, theta0)
    ts, theta, status = _straight_sharded(batch, start, t1, save_dt, method, t1 - window, mesh)
    ts = np.asarray(ts)[0]  # the last `window` only
    theta, status = np.asarray(theta)[:len(speeds)], np.asarray(status)[:len(speeds)]
    half = ts >= t1 - window / 2
    first = ~half
    amp = 0.5 * (theta.max(1) - theta.min(1))
    a1 = 0.5 * (theta[:, first].max(1) - theta[:, first].min(1))
    a2 = 0.5 * (theta[:, half].max(1) - theta[:, half].min(1))
    settled = np.abs(1.0 - a2 / np.maximum(a1, 1e-300)) < 0.02
    return dict(speed=speeds, amplitude=amp, settled=settled, status=status,
                ts=ts, theta1=theta)


def _placed(params, speeds, theta0):
    """The runs' batched parameters and start angles, padded with copies of the last run to a
    multiple of the number of devices and split evenly over them, and the devices' mesh."""
    devices = jax.devices()[:len(speeds)]
    pad = -len(speeds) % len(devices)
    mesh = Mesh(np.array(devices), ("runs",))
    batch = jax.vmap(params.with_speed)(jnp.asarray(np.append(speeds, [speeds[-1]] * pad)))
    start = np.append(theta0, [theta0[-1]] * pad)
    return (*jax.device_put((batch, start), NamedSharding(mesh, PartitionSpec("runs"))), mesh)


def compile_limit_cycle(params: shimmy.ShimmyParams, n_runs: int, *, t1: float = 40.0,
                        window: float = 4.0, save_dt: float = 2e-3,
                        method: str = "integrated") -> None:
    """Compile the program of :func:`limit_cycle_amplitudes` for `n_runs` speeds, before the
    speeds are known.

    The program depends on the number of runs, not on their speeds or start angles, so
    a later ``limit_cycle_amplitudes(params, speeds, ...)`` with ``len(speeds) == n_runs`` and
    the same `t1`, `window`, `save_dt` and `method` (and `params` of the same structure)
    compiles nothing. Meant to be called from a thread while other work runs (what
    ``memjax stability`` does while its other phases use one core).
    """
    n_runs = int(n_runs)
    if n_runs < 1:
        raise ValueError(f"n_runs must be an integer >= 1 (got {n_runs})")
    batch, start, mesh = _placed(params, np.full(n_runs, float(np.asarray(params.v))),
                                 np.zeros(n_runs))
    _straight_sharded.lower(batch, start, t1, save_dt, method, t1 - window, mesh).compile()
