"""One exceptions module, so callers can tell "a check failed" from "the harness broke".

- :class:`CheckFailed`: the solver ran fine but a validated quantity missed its tolerance.
- :class:`HarnessError` and subclasses: something prevented a trustworthy result
  (bad input, missing OpenFOAM, a crashed or timed-out solver run).
"""

from __future__ import annotations


class DpmvalError(Exception):
    """Base of every error dpmval raises on purpose."""


class CheckFailed(DpmvalError):
    """A validation check ran and its value is outside the tolerance."""


class HarnessError(DpmvalError):
    """The harness could not produce a result (as opposed to a failing check)."""


class ParameterError(HarnessError, ValueError):
    """A scene parameter is unknown, mistyped or outside its allowed range.

    Raised before any file is written or any solver runs.
    """

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"parameter '{name}' = {value!r} is not allowed: {allowed}")


class FoamNotFound(HarnessError):
    """No usable OpenFOAM installation with DPMFoam was found."""


class SolverError(HarnessError):
    """An OpenFOAM application failed: non-zero exit, a FATAL ERROR or NaN in its log."""

    def __init__(self, app: str, case: object, reason: str, log_excerpt: str = "",
                 returncode: int | None = None):
        self.app = app
        self.case = case
        self.reason = reason
        self.log_excerpt = log_excerpt
        self.returncode = returncode
        msg = f"{app} failed in {case}: {reason}"
        if log_excerpt:
            msg += "\n--- log excerpt ---\n" + log_excerpt
        super().__init__(msg)


class SolverTimeout(SolverError):
    """An OpenFOAM application exceeded its time limit; its process group was killed."""
