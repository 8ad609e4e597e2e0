"""A closed-form sweep member for the store's tests, where the physics does not matter: it
compiles in a fraction of a second, and its value at every member is known by hand
(``y = sin(a)·b``, ``z = (a, b)``, status 5 where ``a > 2.5``). Importable by the subprocesses
of the fault tests (``python -c``, with this folder on ``PYTHONPATH``)."""

import functools

import jax.numpy as jnp
import numpy as np

from memjax.studies import Grid

#: 7 × 2 = 14 members; with CHUNK = 4: chunks of 4, 4, 4 and 2 members.
GRID = Grid(a=np.linspace(0.0, 3.0, 7), b=[1.0, 2.0])
CHUNK = 4
N_CHUNKS = 4
#: The members with a > 2.5 (a = 3.0, both b) fail with status 5.
STOP = 5


def cheap(member, scale=1.0):
    a, b = member["a"], member["b"]
    return {"y": scale * jnp.sin(a) * b, "z": jnp.stack([a, b]),
            "status": jnp.where(a > 2.5, STOP, 0).astype(jnp.int32)}


cheap.status_messages = ("success", "step limit", "mass matrix", "non-finite state",
                         "solver failed", "constraint violated: a < 2.5")

#: The member that the command line's tests and the fault scripts use.
MEMBER = functools.partial(cheap, scale=2.0)


def expected(grid=GRID, scale=2.0):
    """The hand-computed outputs of MEMBER over `grid` (row-major: a, then b)."""
    members = grid.members()
    return {"y": scale * np.sin(members["a"]) * members["b"],
            "status": np.where(members["a"] > 2.5, STOP, 0)}
