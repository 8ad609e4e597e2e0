"""Linearisation and modal analysis (memjax.studies.stability).

Each test compares with something independent: a central finite-difference Jacobian and the
closed-form eigenvalues of a two-degree-of-freedom system with a linear inerter. The shimmy
model's stability study is tested in tests/paper/test_shimmy_stability.py.
"""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import sort_eigenvalues

import memjax
from memjax.elements import LinearMemInerter
from memjax.models import shimmy
from memjax.studies import stability

# -- a two-degree-of-freedom system with a linear inerter ------------------------------------
# m1 on k1 (and damper c) to ground, m2 on k2 to m1, an inerter b between m1 and m2.
M1, M2, B, K1, K2 = 3.0, 1.5, 0.7, 200.0, 80.0


def two_dof(c, method):
    inerter = LinearMemInerter(B)
    if method == "integrated":
        def lag(t, z, zd, args):  # L̄ = T̄* − V̄ (eq 46): ½ m ζ̇², ½ b ζ̇² (eq 35), ½ k ζ²
            return (0.5 * M1 * zd[0] ** 2 + 0.5 * M2 * zd[1] ** 2
                    + inerter.co_energy(zd[0] - zd[1])
                    - 0.5 * K1 * z[0] ** 2 - 0.5 * K2 * (z[0] - z[1]) ** 2)
        cls = memjax.IntegratedLagrangian
    else:
        def lag(t, x, v, args):
            return (0.5 * M1 * v[0] ** 2 + 0.5 * M2 * v[1] ** 2
                    + inerter.classical_co_energy(x[0] - x[1], v[0] - v[1])
                    - 0.5 * K1 * x[0] ** 2 - 0.5 * K2 * (x[0] - x[1]) ** 2)
        cls = memjax.ClassicalLagrangian

    def diss(t, q, qd, args):
        return 0.5 * c * qd[0] ** 2

    def forces(t, state, args):  # a constant force on m2 (for the equilibrium test)
        return jnp.array([0.0, args])

    return cls(lag, 2, dissipation=diss, forces=forces, names=("x1", "x2"))


def closed_form_eigenvalues(c):
    """Roots of det(λ² M + λ C + K) = 0, expanded by hand (M has the inerter b in it)."""
    coeffs = [(M1 + B) * (M2 + B) - B**2, c * (M2 + B),
              (M1 + B) * K2 + (K1 + K2) * (M2 + B) - 2 * B * K2, c * K2, K1 * K2]
    return sort_eigenvalues(np.roots(coeffs))


@pytest.mark.parametrize("method", ["integrated", "classical"])
@pytest.mark.parametrize("c", [0.0, 7.0])
def test_two_dof_inerter_eigenvalues_match_closed_form(c, method):
    lin = stability.linearize(two_dof(c, method), 0.0)
    lam = sort_eigenvalues(stability.modal_analysis(lin).eigenvalues)
    expected = closed_form_eigenvalues(c)
    if c == 0.0:  # undamped: ω² from the quadratic formula, independent of np.roots
        a = (M1 + B) * (M2 + B) - B**2
        b = (M1 + B) * K2 + (K1 + K2) * (M2 + B) - 2 * B * K2
        w2 = (b + np.array([-1, 1]) * np.sqrt(b * b - 4 * a * K1 * K2)) / (2 * a)
        np.testing.assert_allclose(np.sort(np.abs(lam.imag))[::2], np.sqrt(w2), rtol=1e-12)
    # eigenvalues of a 4x4 matrix from LAPACK against polynomial roots: 1e-10 relative
    np.testing.assert_allclose(lam, expected, rtol=1e-10, atol=1e-10)


def test_equilibrium_of_a_constant_force():
    """K x* = F: x1* = F/k1, x2* = F/k1 + F/k2 (the root-finder against the statics)."""
    system = two_dof(5.0, "integrated")
    x, aux = stability.find_equilibrium(system, 3.0)
    np.testing.assert_allclose(x, [3.0 / K1, 3.0 / K1 + 3.0 / K2], rtol=1e-10)
    lin = stability.linearize(system, 3.0, x=x, aux=aux)
    assert float(jnp.max(jnp.abs(lin.residual))) < 1e-10


def test_jacobian_matches_central_differences():
    """jax.jacfwd of the shimmy model's vector field at a state away from equilibrium (every
    term nonlinear: mem-inerter B(x), Magic Formula) against central differences."""
    rng = np.random.default_rng(3)
    params = shimmy.ShimmyParams.for_load("half", v=20.0, reciprocal_caster_torque=True)
    system = shimmy.integrated_system()
    args = (params, shimmy.pulse_road(params, delay=0.05))
    z = jnp.asarray(np.concatenate([rng.normal(0, 5e-3, 9), rng.normal(0, 5e-2, 9),
                                    rng.normal(0, 1e-2, 2)]))
    zeta = jnp.asarray(rng.normal(0, 1e-3, 9))
    t = jnp.asarray(0.1)
    f = jax.jit(lambda z_: stability.vector_field(system, t, z_, args, zeta))
    jac = np.asarray(jax.jit(jax.jacfwd(f))(z))
    scale = np.maximum(np.abs(z), 1e-3)
    fd = np.empty_like(jac)
    for j in range(z.shape[0]):
        h = 1e-5 * scale[j]
        e = jnp.zeros_like(z).at[j].set(h)
        fd[:, j] = (np.asarray(f(z + e)) - np.asarray(f(z - e))) / (2 * h)
    # central differences with h = 1e-5·|z_j|: truncation O(h²) and rounding O(ε/h) ≈ 1e-9
    # of the column scale; 1e-6 of the largest entry of each row leaves room for both.
    tol = 1e-6 * np.max(np.abs(jac), axis=1, keepdims=True) + 1e-9
    assert np.all(np.abs(jac - fd) <= tol), np.max(np.abs(jac - fd) / tol)
