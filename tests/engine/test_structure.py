"""Mass-matrix structure: detection, colouring, unrolled sparse Cholesky (engine._structure)."""

import jax.numpy as jnp
import numpy as np
import pytest

from memjax import IntegratedLagrangian
from memjax.engine._masssolve import mass_solver
from memjax.engine._structure import MassStructure


def chain_lagrangian(t, zeta, zeta_dot, args):
    """Masses in a chain coupled by mem-inerter-like nonlinear inertances between neighbours:
    a banded (tridiagonal) mass matrix, plus a nonlinear spring potential."""
    x = zeta_dot
    kinetic = 0.5 * jnp.sum(jnp.arange(1.0, 7.0) * x**2)
    rel = x[1:] - x[:-1]
    inerter = jnp.sum(2.0 * rel**2 - 3.0 * rel**3)  # δ-like co-energy of each link
    return kinetic + inerter - 0.5 * jnp.sum(zeta**2) - 0.1 * jnp.sum(zeta**4) + t * zeta[0]


def test_detected_pattern_colours_and_fill():
    system = IntegratedLagrangian(chain_lagrangian, 6).with_mass_structure()
    s = system.mass_structure
    expected = np.abs(np.subtract.outer(np.arange(6), np.arange(6))) <= 1  # tridiagonal
    np.testing.assert_array_equal(np.asarray(s.pattern), expected)
    # a tridiagonal pattern needs 3 colours (columns j, j+3 share no row), not 6 jvps
    assert len(s.colours) == 3
    for group in s.colours:
        rows = np.asarray(s.pattern)[:, list(group)]
        assert np.all(rows.sum(axis=1) <= 1)
    # a banded matrix has no fill-in beyond its band
    np.testing.assert_array_equal(np.asarray(s.fill), np.tril(expected))


def test_structured_accelerations_equal_dense():
    dense = IntegratedLagrangian(chain_lagrangian, 6)
    structured = dense.with_mass_structure()
    rng = np.random.default_rng(0)
    for _ in range(5):
        state = dense.initial_state(rng.normal(0, 0.05, 6), rng.normal(0, 1, 6),
                                    zeta0=rng.normal(0, 0.5, 6))
        a = dense.accelerations(0.3, state)
        b = structured.accelerations(0.3, state)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-12 * float(jnp.max(jnp.abs(a))))
        np.testing.assert_allclose(structured.mass_matrix(0.3, state),
                                   dense.mass_matrix(0.3, state), rtol=1e-14, atol=1e-14)


@pytest.mark.parametrize("seed", range(3))
def test_structured_cholesky_against_numpy(seed):
    rng = np.random.default_rng(seed)
    n = 7
    pattern = rng.uniform(size=(n, n)) < 0.3
    s = MassStructure.from_pattern(pattern)
    p = np.asarray(s.pattern)
    a = rng.normal(size=(n, n)) * p
    m = a @ a.T * 0 + np.where(p, a + a.T, 0.0) + n * 4 * np.eye(n)  # symmetric, dominant
    b = rng.normal(size=n)
    solve = mass_solver(s, 1e-12)  # the structured solve the systems use
    y, ok = solve(jnp.asarray(m), jnp.asarray(b))
    assert bool(ok)
    np.testing.assert_allclose(y, np.linalg.solve(m, b), rtol=1e-12)
    # an indefinite matrix of the same pattern is flagged, and the solution is zero, not NaN
    y, ok = solve(jnp.asarray(m - 10 * n * np.eye(n)), jnp.asarray(b))
    assert not bool(ok)
    assert np.all(np.asarray(y) == 0.0)


def test_pattern_must_be_square():
    with pytest.raises(ValueError, match="pattern must be a square"):
        MassStructure.from_pattern(np.ones((2, 3), bool))


def test_stated_pattern_gives_the_detected_structure_and_rejects_a_wrong_shape():
    """with_mass_pattern builds the same structure as detection for the chain (a banded
    pattern, stated from its springs' and masses' couplings by hand), and refuses a pattern
    of the wrong shape with a line naming it."""
    detected = IntegratedLagrangian(chain_lagrangian, 6).with_mass_structure()
    band = np.abs(np.subtract.outer(np.arange(6), np.arange(6))) <= 1
    stated = IntegratedLagrangian(chain_lagrangian, 6).with_mass_pattern(band)
    assert stated.mass_structure == detected.mass_structure
    with pytest.raises(ValueError, match=r"pattern must have shape \(n_dof, n_dof\) = \(6, 6\)"):
        IntegratedLagrangian(chain_lagrangian, 6).with_mass_pattern(np.eye(5, dtype=bool))
