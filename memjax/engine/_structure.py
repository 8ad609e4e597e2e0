"""The sparsity structure of a mass matrix, found once and exploited at every evaluation.

The mass matrix ``M = ∂²L̄/∂ζ̇²`` of a mechanical model has a fixed pattern: a mass couples only
the coordinates that share an element. memjax finds the pattern once (numerically, at random
states, outside any trace) and then

* derives ``M`` with one Jacobian-vector product per *colour* of the pattern's column
  intersection graph instead of one per coordinate (compressed Hessian evaluation, Curtis-Powell-
  Reid colouring), and
* factors and solves ``M y = b`` with a Cholesky decomposition unrolled into scalar operations
  that skips the structural zeros (with their symbolic fill-in). Unrolled, the factorisation is a
  handful of element-wise operations, which vectorise over a batch of simulations; a batched
  LAPACK call per small matrix does not.

The structure is a static property of a system; nothing here is specific to one model.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class MassStructure(eqx.Module):
    """Sparsity pattern of a symmetric mass matrix, its column colouring and Cholesky fill-in.

    **Fields:**

    - `pattern`: ``n × n`` tuple of bools, ``True`` where ``M`` may be non-zero.
    - `colours`: tuple of colour groups (tuples of column indices) such that no two columns of
      one group share a non-zero row.
    - `fill`: ``n × n`` tuple of bools, the pattern of the Cholesky factor (lower triangle).
    """

    pattern: tuple[tuple[bool, ...], ...] = eqx.field(static=True)
    colours: tuple[tuple[int, ...], ...] = eqx.field(static=True)
    fill: tuple[tuple[bool, ...], ...] = eqx.field(static=True)

    @staticmethod
    def from_pattern(pattern) -> MassStructure:
        p = np.asarray(pattern, dtype=bool)
        if p.ndim != 2 or p.shape[0] != p.shape[1]:
            raise ValueError(f"pattern must be a square boolean matrix (got shape {p.shape})")
        p = p | p.T | np.eye(p.shape[0], dtype=bool)
        return MassStructure(pattern=_tuple2(p), colours=_colour(p), fill=_tuple2(_fill_in(p)))

    @property
    def n(self) -> int:
        return len(self.pattern)

    @property
    def dense(self) -> bool:
        return all(all(row) for row in self.pattern)


def _tuple2(a) -> tuple[tuple[bool, ...], ...]:
    return tuple(tuple(bool(v) for v in row) for row in a)


def _colour(p: np.ndarray) -> tuple[tuple[int, ...], ...]:
    """Greedy colouring of the column intersection graph (columns conflict if they share a row)."""
    n = p.shape[0]
    conflict = (p.T.astype(int) @ p.astype(int)) > 0
    colour_of = [-1] * n
    for j in range(n):
        taken = {colour_of[k] for k in range(n) if conflict[j, k] and colour_of[k] >= 0}
        colour_of[j] = next(c for c in range(n) if c not in taken)
    groups = [tuple(j for j in range(n) if colour_of[j] == c) for c in range(max(colour_of) + 1)]
    return tuple(groups)


def _fill_in(p: np.ndarray) -> np.ndarray:
    """Symbolic Cholesky: the lower-triangular pattern of L with ``L Lᵀ = M`` (no pivoting)."""
    n = p.shape[0]
    f = np.tril(p).copy()
    for j in range(n):
        rows = [i for i in range(j + 1, n) if f[i, j]]
        for a in rows:
            for b in rows:
                if a >= b:
                    f[a, b] = True
    return f


def detect_structure(mass_fn, samples) -> MassStructure:
    """Pattern of ``mass_fn(sample)`` over concrete samples (OR of the non-zeros).

    A random state makes an accidental zero of a structurally non-zero entry a measure-zero
    event; several samples make it negligible.
    """
    pattern = None
    for sample in samples:
        m = np.asarray(jax.device_get(mass_fn(sample)))
        nz = np.abs(m) > 0
        pattern = nz if pattern is None else pattern | nz
    return MassStructure.from_pattern(pattern)


def compressed_mass(structure: MassStructure, directional, dtype):
    """``M`` from one directional derivative per colour.

    `directional(tangent)` must return ``(∂p/∂q̇) · tangent``; for colour group ``c`` with
    tangent ``Σ_{j∈c} e_j`` the result holds ``M[i, j]`` at every non-zero ``(i, j)``, ``j ∈ c``.
    """
    n = structure.n
    tangents = np.zeros((len(structure.colours), n))
    colour_of = np.zeros(n, dtype=int)
    for c, group in enumerate(structure.colours):
        tangents[c, list(group)] = 1.0
        colour_of[list(group)] = c
    compressed = directional(jnp.asarray(tangents, dtype))  # (n_colours, n): row c = Σ M[:, j∈c]
    pattern = np.asarray(structure.pattern)
    rows, cols = np.nonzero(pattern)
    mass = jnp.zeros((n, n), dtype).at[rows, cols].set(compressed[colour_of[cols], rows])
    return mass


def structured_cholesky(structure: MassStructure, mass, pivot_tol):
    """The Cholesky factor ``L Lᵀ = M`` unrolled into scalar operations over the fill pattern.

    **Returns:** ``(chol, ok)``: ``chol[i][j]`` the entries of ``L`` on the fill pattern
    (``None`` elsewhere) and ``ok``, ``False`` if a pivot is not positive relative to
    ``pivot_tol × max diag M`` (singular or indefinite ``M``); a failed pivot is replaced by
    1, so that the factor stays finite for a finite ``M``.
    """
    n = structure.n
    fill = structure.fill
    scale = jnp.max(jnp.abs(jnp.diagonal(mass)))
    chol = [[None] * n for _ in range(n)]
    ok = jnp.asarray(True)
    for j in range(n):
        s = mass[j, j] - sum((chol[j][k] ** 2 for k in range(j) if fill[j][k]), 0.0)
        good = s > pivot_tol * scale
        ok = ok & good
        d = jnp.sqrt(jnp.where(good, s, 1.0))
        chol[j][j] = d
        for i in range(j + 1, n):
            if fill[i][j]:
                off = mass[i, j] - sum((chol[i][k] * chol[j][k] for k in range(j)
                                        if fill[i][k] and fill[j][k]), 0.0)
                chol[i][j] = off / d
    return chol, ok


def structured_substitute(structure: MassStructure, chol, rhs):
    """``y = L⁻ᵀ L⁻¹ rhs`` for a factor of :func:`structured_cholesky`: the forward and the
    backward substitution, skipping the structural zeros of ``L``."""
    n = structure.n
    fill = structure.fill
    z = [None] * n
    for i in range(n):
        z[i] = (rhs[i] - sum((chol[i][k] * z[k] for k in range(i) if fill[i][k]), 0.0)
                ) / chol[i][i]
    y = [None] * n
    for i in reversed(range(n)):
        y[i] = (z[i] - sum((chol[k][i] * y[k] for k in range(i + 1, n) if fill[k][i]), 0.0)
                ) / chol[i][i]
    return jnp.stack(y)
