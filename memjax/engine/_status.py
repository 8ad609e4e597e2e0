"""Status codes of a simulation run (a public enumeration, like diffrax's ``RESULTS``).

A run is never silently wrong: each member of a batch carries one integer status,
``Solution.status``. Codes ``0 .. 4`` are fixed (:class:`Status`); a system with named
constraints adds one code per constraint, starting at :attr:`Status.FIRST_CONSTRAINT`, in the
order the constraints were given (``system.status_messages`` lists them all).
"""

import enum


class Status(enum.IntEnum):
    """Why a run ended. Compare ``Solution.status`` against these (``sol.status ==
    Status.SUCCESS``); an ``IntEnum`` compares equal to its integer code, also inside arrays.
    """

    SUCCESS = 0
    MAX_STEPS = 1
    MASS_MATRIX = 2
    NONFINITE = 3
    SOLVER_FAILED = 4
    #: The code of a system's first named constraint; constraint ``i`` has code ``5 + i``.
    FIRST_CONSTRAINT = 5

    @staticmethod
    def constraint(index: int) -> int:
        """The status code of a system's constraint number `index` (in the order given)."""
        return Status.FIRST_CONSTRAINT + index


BASE_MESSAGES = (
    "success",
    "step limit (max_steps) reached before t1",
    "mass matrix singular or not positive definite",
    "non-finite state",
    "solver failed (step size collapsed or nonlinear solve failed)",
)


def status_messages(constraint_names: tuple[str, ...]) -> tuple[str, ...]:
    """All status messages of a system with these named constraints, indexed by status code."""
    return BASE_MESSAGES + tuple(f"constraint violated: {name}" for name in constraint_names)
