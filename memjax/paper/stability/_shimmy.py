"""The stability questions of the shimmy model (paper Section 6.2) in linear form: straight
running on a flat road, its modes, and its least-damped modes over speed and load.

Straight running at constant speed on a flat road is an equilibrium at the zero state: all
coordinates, velocities and slip angles zero (the potential of eq 64 is measured from the
static position; the tire loads sit at their static value, eq 77). Speed enters the linear
dynamics only through the slip-angle relaxation of eq 78, ``α̇ = −(v/σ)(α + θ) + (a_m/σ) θ̇``.

Two facts of the model's structure show in every table below:

- The damper nodes ``z_s1``, ``z_s2`` have no restoring force (a mem-inerter on one side, the
  damper c4 on the other): two eigenvalues are exactly zero, and their positions are removed
  (:meth:`~Linearization.reduced`).
- Without ``reciprocal_caster_torque``, the steering states ``(θ1, θ2, θ3, α1, α2)`` form an
  autonomous block: eq 66 couples θ into the wheel forces, but nothing vertical acts back on θ
  (and ``∂F_Y/∂F_z = 0`` at ``α = 0``). The vertical modes are then independent of speed, and
  the steering modes, hence the critical speed, independent of the suspension and of the
  mem-inerter geometry. With ``reciprocal_caster_torque=True`` the coupling is two-way.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from memjax.engine.internal import is_concrete
from memjax.models import shimmy
from memjax.studies.stability import (
    Linearization,
    Modes,
    family_abscissa,
    linearize,
    modal_analysis,
)

#: Readable names of the shimmy model's coordinates (for mode labels).
SHIMMY_LABELS = {"theta1": "shimmy left wheel", "theta2": "shimmy right wheel",
                 "theta3": "pitman arm", "z_b": "body bounce", "z_w1": "wheel hop left",
                 "z_w2": "wheel hop right", "z_s1": "damper node left",
                 "z_s2": "damper node right", "theta_r": "body roll"}
#: Indices of the steering coordinates (θ1, θ2, θ3): the family whose loss of damping is shimmy.
STEERING = (0, 1, 2)
#: State indices of the node positions z_s1, z_s2: structurally zero eigenvalues.
NEUTRAL = (6, 7)


class StraightRoad(shimmy.AbstractRoad):
    """A flat road, ``q = ξ = 0``: straight running at constant speed, the equilibrium whose
    stability decides shimmy.

    **Fields:**

    - `speed`: v [m/s] (must equal ``ShimmyParams.v``).
    """

    speed: Float[Array, ""]

    def profile(self, t):
        return jnp.zeros(2, jnp.result_type(self.speed, float))

    def integral(self, t):
        return jnp.zeros(2, jnp.result_type(self.speed, float))

    @property
    def duration(self) -> float:
        return float("inf")


def shimmy_linearization(params: shimmy.ShimmyParams, method: str = "integrated", *,
                         reduce: bool = True) -> Linearization:
    """Linearisation of the shimmy model about straight running at ``params.v``.

    **Arguments:**

    - `params`: :class:`memjax.models.shimmy.ShimmyParams` (speed `v`, load `m_b`, ...).
    - `method`: ``"integrated"`` or ``"classical"`` (the same linearisation; tested).
    - `reduce`: remove the two node positions ``z_s1``, ``z_s2`` (structural zeros).

    **Returns:**

    A :class:`Linearization` in ``(x, v, α)``: 20 states, or 18 reduced.
    """
    return _linearization(_strong(params), method, reduce)


def _strong(params):
    """`params` with every inexact leaf not weakly typed: a default made from a Python float
    is weakly typed, a value set by a ``with_*`` setter is not, and a compiled function would
    otherwise compile once for each mixture."""
    return jax.tree.map(lambda x: jnp.asarray(x, dtype=x.dtype) if eqx.is_inexact_array(x)
                        else x, params)


# The compiled functions take every argument positionally, so that a call that leaves a
# default out and one that spells it out share one compiled program.
@eqx.filter_jit
def _linearization(params, method, reduce):
    system = shimmy.system_for(method)
    lin = linearize(system, (params, StraightRoad(speed=params.v)))
    return lin.reduced(NEUTRAL) if reduce else lin


def shimmy_modes(params: shimmy.ShimmyParams, method: str = "integrated") -> Modes:
    """:func:`modal_analysis` of :func:`shimmy_linearization` (reduced)."""
    return _modes(_strong(params), method)


@eqx.filter_jit
def _modes(params, method):
    return modal_analysis(_linearization(params, method, True))


def steering_abscissa(params: shimmy.ShimmyParams, method: str = "integrated"):
    """Largest real part [1/s] of the steering (shimmy) modes at ``params.v``: negative while
    straight running is stable against shimmy, zero at the Hopf point. Differentiable in
    `params`."""
    return _steering(shimmy_modes(params, method))


@jax.jit
def _steering(modes):
    # One small program: evaluated eagerly, each operation would compile its own.
    return family_abscissa(modes, STEERING)


class StabilityMap(eqx.Module):
    """Least-damped modes over a grid of speeds × a second parameter.

    **Fields:**

    - `speeds`: [m/s], shape ``(S,)``.
    - `values`: the second parameter's values, shape ``(P,)``.
    - `steering_abscissa`: largest real part of the steering modes [1/s], ``(S, P)``.
    - `steering_damping`: smallest damping ratio of the steering modes, ``(S, P)``.
    - `abscissa`: largest real part of all modes (structural zeros removed), ``(S, P)``.
    - `min_damping`: smallest damping ratio of all modes, ``(S, P)``.
    - `min_damping_frequency`: natural frequency of that mode [Hz], ``(S, P)``.
    """

    speeds: Float[Array, " S"]
    values: Float[Array, " P"]
    steering_abscissa: Float[Array, "S P"]
    steering_damping: Float[Array, "S P"]
    abscissa: Float[Array, "S P"]
    min_damping: Float[Array, "S P"]
    min_damping_frequency: Float[Array, "S P"]


def _summary(params, threshold=0.5):
    modes = shimmy_modes(params)
    share = jnp.sum(modes.shares[jnp.asarray(STEERING), :], axis=0)
    steer = share > threshold
    zeta = modes.damping_ratio
    k = jnp.argmin(zeta)
    return (jnp.max(jnp.where(steer, modes.eigenvalues.real, -jnp.inf)),
            jnp.min(jnp.where(steer, zeta, jnp.inf)), jnp.max(modes.eigenvalues.real),
            zeta[k], modes.natural_frequency[k])


@eqx.filter_jit
def _map(batch):
    return jax.vmap(_summary)(batch)


def stability_map(params: shimmy.ShimmyParams, speeds, values,
                  setter=shimmy.ShimmyParams.with_load) -> StabilityMap:
    """Least-damped modes over ``speeds × values``: the grid's parameters are set first, then
    one compiled, vmapped program takes them all, the same program for every setter and base
    (a map over load and one over trail of the same size compile once).

    **Arguments:**

    - `params`: base parameters.
    - `speeds`: speeds [m/s], shape ``(S,)``.
    - `values`: values of the second parameter, shape ``(P,)``.
    - `setter`: ``setter(params, value) -> params`` (default
      :meth:`~memjax.models.shimmy.ShimmyParams.with_load`: sprung mass in kg).

    **Returns:**

    A :class:`StabilityMap`.
    """
    # Concrete grids are laid out on the host (eager jax.numpy would compile a program per
    # operation); under a trace (e.g. inside jax.jit) with jax.numpy.
    traced = not is_concrete(*jax.tree.leaves((params, speeds, values)))
    xp = jnp if traced else np
    speeds, values = xp.asarray(speeds, float), xp.asarray(values, float)
    grid_v, grid_x = (g.ravel() for g in xp.meshgrid(speeds, values, indexing="ij"))
    batch = _grid_params(params, grid_v, grid_x, setter)
    out = _map(batch)
    shape = (speeds.shape[0], values.shape[0])
    put = jnp.asarray if traced else jax.device_put
    return StabilityMap(put(speeds), put(values), *(put(xp.asarray(o).reshape(shape))
                                                    for o in out))


@eqx.filter_jit
def _grid_params(params, speeds, values, setter):
    return _strong(jax.vmap(lambda v, x: setter(params, x).with_speed(v))(speeds, values))
