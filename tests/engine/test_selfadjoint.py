"""Self-adjointness conditions (paper eqs 30-33) on systems whose verdict is known by hand."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from memjax import SelfAdjointReport, check_self_adjoint
from memjax.elements import FluidMemInerter


def _samples(n, m=7, seed=0, scale_x=1.0, scale_v=1.0):
    rng = np.random.default_rng(seed)
    return scale_x * rng.uniform(-1, 1, (m, n)), scale_v * rng.uniform(-1, 1, (m, n))


def _eq25(c):
    """Eq 25 (with the Ḃ_M ẋ term of eq 24 and a damper c): A = M + B(x),
    B = B'(x) ẋ² + c ẋ + k x, with the fluid mem-inerter (B' = −b0)."""
    mem = FluidMemInerter()
    M, k = 300.0, 2.0e4

    def A(x, xd):
        return jnp.reshape(M + mem.inertance(x[0]), (1, 1))

    def B(x, xd):
        dB = jax.grad(mem.inertance)(x[0])
        return jnp.stack([dB * xd[0] ** 2 + c * xd[0] + k * x[0]])

    return A, B, float(mem.b0)


@pytest.mark.parametrize("c", [0.0, 150.0])
def test_eq25_memory_system_is_not_self_adjoint(c):
    A, B, b0 = _eq25(c)
    xs, xds = _samples(1, scale_x=0.04, scale_v=0.5)
    report = check_self_adjoint(A, B, (xs, xds))
    assert isinstance(report, SelfAdjointReport)
    assert not report.is_self_adjoint
    assert "eq33" in report.failed
    # Hand residual of (33): lhs 2 (2 B' ẋ + c), rhs 2 B' ẋ, so |lhs − rhs| = |2 B' ẋ + 2c|
    # with B' = −b0; the other conditions are trivial in one dimension.
    expected = np.max(np.abs(-2 * b0 * xds[:, 0] + 2 * c))
    assert report.conditions["eq33"].abs_residual == pytest.approx(expected, rel=1e-12)
    assert report.failed == ("eq33",)


def test_classical_eq27_is_self_adjoint():
    # The classical equation (27), with ½ B' ẋ², does come from the Lagrangian (26): it passes,
    # although it is the wrong physics (Section 4.1).
    mem = FluidMemInerter()
    M, k = 300.0, 2.0e4

    def A(x, xd):
        return jnp.reshape(M + mem.inertance(x[0]), (1, 1))

    def B(x, xd):
        return jnp.stack([0.5 * jax.grad(mem.inertance)(x[0]) * xd[0] ** 2 + k * x[0]])

    report = check_self_adjoint(A, B, _samples(1, scale_x=0.04, scale_v=0.5))
    assert report.is_self_adjoint, str(report)
    assert report.failed == ()


def test_conservative_mass_spring_chain_is_self_adjoint():
    # Three masses between walls: constant symmetric A = M, B = K x with K symmetric.
    M = np.diag([1.0, 2.0, 1.5])
    K = np.array([[3.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 4.0]]) * 1e3
    report = check_self_adjoint(lambda x, xd: jnp.asarray(M), lambda x, xd: K @ x, _samples(3))
    assert report.is_self_adjoint, str(report)
    # Every term is exact: the residuals are exactly zero.
    assert all(c.abs_residual == 0.0 for c in report.conditions.values())


def test_double_pendulum_is_self_adjoint():
    # Nonlinear conservative system with configuration-dependent A; equations written out by
    # hand (the textbook double pendulum), not derived here from a Lagrangian.
    m1, m2, l1, l2, g = 1.0, 0.7, 0.9, 0.6, 9.81

    def A(q, qd):
        c = m2 * l1 * l2 * jnp.cos(q[0] - q[1])
        return jnp.array([[(m1 + m2) * l1**2, c], [c, m2 * l2**2]])

    def B(q, qd):
        s = m2 * l1 * l2 * jnp.sin(q[0] - q[1])
        return jnp.array(
            [
                s * qd[1] ** 2 + (m1 + m2) * g * l1 * jnp.sin(q[0]),
                -s * qd[0] ** 2 + m2 * g * l2 * jnp.sin(q[1]),
            ]
        )

    samples = _samples(2, scale_x=2.0, scale_v=3.0)
    report = check_self_adjoint(A, B, samples)
    assert report.is_self_adjoint, str(report)

    # A wrong sign on one centripetal term breaks (33), as the Ḃ term of eq 25 does.
    def B_wrong(q, qd):
        return B(q, qd).at[1].add(2 * m2 * l1 * l2 * jnp.sin(q[0] - q[1]) * qd[0] ** 2)

    wrong = check_self_adjoint(A, B_wrong, samples)
    assert "eq33" in wrong.failed


def test_charged_particle_in_nonuniform_field_is_self_adjoint():
    # m ẍ = ẋ × b(x) e_z in the plane: a velocity-dependent, x-dependent gyroscopic force that
    # has a Lagrangian (with a vector potential), so (32) holds non-trivially.
    def A(x, xd):
        return 2.0 * jnp.eye(2)

    def B(x, xd):
        b = 1.0 + x[0] ** 2 + 0.5 * jnp.sin(x[1])
        return jnp.array([-b * xd[1], b * xd[0]])

    report = check_self_adjoint(A, B, _samples(2))
    assert report.is_self_adjoint, str(report)


def test_linear_damper_violates_eq13():
    # Section 3.2: M ẍ + b ẍ + c ẋ + f̂(x) = 0 with constant A, so (33) is eq 13 and fails for
    # c != 0, with lhs 2c against rhs 0: the relative residual is exactly 1.
    M, b, c = 2.0, 0.5, 0.3

    def A(x, xd):
        return jnp.array([[M + b]])

    def B(x, xd):
        return c * xd + x**3 + x

    report = check_self_adjoint(A, B, _samples(1))
    assert report.failed == ("eq33",)
    assert report.conditions["eq33"].abs_residual == pytest.approx(2 * c, rel=1e-14)
    assert report.conditions["eq33"].rel_residual == pytest.approx(1.0, rel=1e-14)
    # Without the damper, the same system passes.
    assert check_self_adjoint(A, lambda x, xd: x**3 + x, _samples(1)).is_self_adjoint


def test_each_condition_can_fail():
    samples = _samples(2)
    eye = lambda x, xd: jnp.eye(2)  # noqa: E731
    # (30): non-symmetric A.
    asym = check_self_adjoint(
        lambda x, xd: jnp.array([[1.0, 0.2], [0.0, 1.0]]), lambda x, xd: x, samples
    )
    assert "eq30" in asym.failed
    # (31): A depending on ẋ without the symmetry of a third derivative of L.
    a31 = check_self_adjoint(
        lambda x, xd: jnp.array([[1.0 + xd[1] ** 2, 0.0], [0.0, 1.0]]), lambda x, xd: x, samples
    )
    assert "eq31" in a31.failed
    # (32): a circulatory (non-symmetric) stiffness.
    K = jnp.array([[2.0, 1.0], [-1.0, 2.0]])
    circ = check_self_adjoint(eye, lambda x, xd: K @ x, samples)
    assert circ.failed == ("eq32",)
    assert circ.conditions["eq32"].abs_residual == pytest.approx(2.0, rel=1e-14)


def test_residual_is_scale_invariant():
    # Changing units (multiplying the whole equation by 1e6) changes neither the verdict nor
    # the relative residuals.
    A, B, _ = _eq25(150.0)
    samples = _samples(1, scale_x=0.04, scale_v=0.5)
    r1 = check_self_adjoint(A, B, samples)
    r2 = check_self_adjoint(lambda x, xd: 1e6 * A(x, xd), lambda x, xd: 1e6 * B(x, xd), samples)
    assert r1.failed == r2.failed
    for name in ("eq30", "eq31", "eq32", "eq33"):
        assert r2.conditions[name].rel_residual == pytest.approx(
            r1.conditions[name].rel_residual, rel=1e-12, abs=1e-15
        )


def test_nan_counts_as_failure():
    report = check_self_adjoint(
        lambda x, xd: jnp.eye(1), lambda x, xd: jnp.sqrt(x - 10.0), _samples(1)
    )
    assert not report.is_self_adjoint


def test_report_str_and_input_validation():
    A, B, _ = _eq25(0.0)
    text = str(check_self_adjoint(A, B, _samples(1)))
    assert "NOT self-adjoint" in text
    assert re.search(r"eq33 FAIL", text)
    assert re.search(r"eq30 ok", text)
    with pytest.raises(ValueError, match="samples must be two arrays of equal shape"):
        check_self_adjoint(A, B, (np.zeros((3, 1)), np.zeros((2, 1))))
    with pytest.raises(ValueError, match=re.escape("A must return shape (2, 2)")):
        check_self_adjoint(A, B, (np.zeros((3, 2)), np.zeros((3, 2))))
