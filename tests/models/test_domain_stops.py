"""Every model built from the elements stops a run that leaves a mem-inerter's domain on the
lower side (x <= −w/2, where eq 56 would put more channel on the piston than the device has),
with the stroke status, and its valid window ends inside the domain."""

import jax.numpy as jnp
import numpy as np
import pytest

import memjax
from memjax.elements import FluidMemInerter, FractionalMemDamper, LinearDamper
from memjax.models import examples, fractional, shimmy

ZS1 = shimmy.COORDINATES.index("z_s1")
W = 0.1  # Table 1 piston width: the domain is (−0.05, 0.05) m.


def _assert_stopped_inside(sol, code, t1, stroke):
    assert int(sol.status) == code
    assert 0.0 < float(sol.t_final) < t1
    valid = np.asarray(sol.valid)
    assert valid.sum() >= 2
    inside = np.asarray(stroke)[valid]
    assert np.all(np.isfinite(inside))
    assert np.all((inside > -W / 2) & (inside < W / 2))


@pytest.mark.parametrize("system", [examples.FIGURE4, examples.FIGURE4_CLASSICAL],
                         ids=["integrated", "classical"])
def test_figure4_run_driven_below_lower_end_stops_inside(system):
    # From rest position with ẋ = −0.5 m/s the free response passes x = −w/2 at about 0.15 s.
    state0 = system.initial_state(jnp.zeros(1), jnp.array([-0.5]))
    sol = memjax.simulate(system, state0, examples.figure4_args(), t1=1.0,
                          ts=jnp.linspace(0.0, 1.0, 201), steps=400)
    _assert_stopped_inside(sol, memjax.Status.FIRST_CONSTRAINT, 1.0, sol.state.x[:, 0])
    assert "domain" in sol.message()
    # Where it stopped, the stroke had crossed the lower end (not the upper one).
    assert float(sol.final_state.x[0]) <= -W / 2


def test_figure4_fractional_run_driven_below_lower_end_stops_inside():
    damper = FractionalMemDamper(LinearDamper(5.0), 0.5, max_rate=400.0)
    out = fractional.figure4_fractional_response(FluidMemInerter(), 10.0, 1000.0, damper, -0.5,
                                                 solution=True)
    sol = out["solution"]
    _assert_stopped_inside(sol, memjax.Status.FIRST_CONSTRAINT, 2.0, sol.state.x[:, 0])
    assert float(sol.final_state.x[0]) <= -W / 2


@pytest.mark.slow  # ~30 s a method (compiling); tests/models/test_shimmy.py's narrow-piston
# run stops at the lower end in the default tier
@pytest.mark.parametrize("method", ["integrated", "classical"])
def test_shimmy_run_driven_below_lower_end_stops_with_stroke_status(method):
    params = shimmy.ShimmyParams()
    x0, v0, aux0 = params.initial_coordinates()
    # The left node z_s1 starts 48 mm up and moving up at 1 m/s: the left stroke
    # x_1 = r z_w1 − z_s1 starts at −48 mm and falls through −w/2 within milliseconds.
    x0 = x0.at[ZS1].set(0.048)
    v0 = v0.at[ZS1].set(1.0)
    state0 = shimmy.system_for(method).initial_state(x0, v0, aux0)
    t1 = 0.05
    sol = shimmy.simulate_shimmy(params, shimmy.pulse_road(params), method=method, t1=t1,
                                 state0=state0, save_dt=1e-4)
    stroke = shimmy.strokes(params, sol.state.x)[:, 0]
    _assert_stopped_inside(sol, memjax.Status.constraint(0), t1, stroke)
    assert sol.message() == "constraint violated: " + shimmy.STROKE_CONSTRAINTS[0]
    assert float(shimmy.strokes(params, sol.final_state.x)[0]) <= -W / 2
