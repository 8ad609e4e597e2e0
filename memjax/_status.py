"""Status codes of a simulation run.

A run is never silently wrong: each member of a batch carries one integer status. Codes
``0 .. 4`` are fixed; a system with named constraints adds one code per constraint, starting at
:data:`FIRST_CONSTRAINT`, in the order the constraints were given.
"""

SUCCESS = 0
MAX_STEPS = 1
MASS_MATRIX = 2
NONFINITE = 3
SOLVER_FAILED = 4
FIRST_CONSTRAINT = 5

BASE_MESSAGES = (
    "success",
    "step limit (max_steps) reached before t1",
    "mass matrix singular or not positive definite",
    "non-finite state",
    "solver failed (step size collapsed or nonlinear solve failed)",
)


def status_messages(constraint_names: tuple[str, ...]) -> tuple[str, ...]:
    """All status messages of a system, indexed by status code."""
    return BASE_MESSAGES + tuple(f"constraint violated: {name}" for name in constraint_names)
