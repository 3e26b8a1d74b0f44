"""Integer outcome codes that kernels return, and their messages for Python.

Kernels return the plain integers; ``MESSAGES`` turns them into words outside the kernels
(diffrax's RESULTS enum, mapped onto numba).
"""

from __future__ import annotations

OK = 0  # the case ran to t_end
NONFINITE = 1  # a NaN or Inf appeared in the state
DIVERGED = 2  # a monitored output grew past the divergence bound
NEWTON_FAILED = 3  # Newmark's Newton iteration did not converge within its iteration cap
LINEAR_LIMIT = 4  # finite, but the tip deflection left the range of the linear model
CASE_ERROR = 5  # the case raised an error (set outside the kernels; the sweep goes on)

# Outcomes that flag a case whose numbers are kept (the run reached t_end): warnings, not
# failures, in the run's summary.
FLAGS = (LINEAR_LIMIT,)

MESSAGES = {
    OK: "ok",
    NONFINITE: "non-finite value (NaN or Inf) in the state",
    DIVERGED: "a monitored output exceeded the divergence bound",
    NEWTON_FAILED: "Newton iteration of the implicit step did not converge",
    LINEAR_LIMIT: "tip deflection exceeded the validity bound of the linear model",
    CASE_ERROR: "the case raised an error (its message is in the file's case_errors)",
}


def describe(code: int) -> str:
    """Message for a status code (unknown codes are named as such)."""
    return MESSAGES.get(int(code), f"unknown status {int(code)}")
