"""Every error coorgrasp-drake raises on purpose derives from `CoorgraspError`.

Each message names the bad field or value and says how to fix it, so that a user
who composes our systems into their own diagram can act on it without reading
the source.
"""

from __future__ import annotations

from collections.abc import Iterable


class CoorgraspError(Exception):
    """Base class of all coorgrasp-drake errors."""


class InvalidInput(CoorgraspError, ValueError):
    """An argument has the wrong shape, is not finite, or breaks an invariant."""


class ConfigError(CoorgraspError, ValueError):
    """A configuration field (from code or YAML) has an invalid value."""

    def __init__(self, field: str, value, fix: str):
        self.field = field
        self.value = value
        super().__init__(f"config field '{field}' = {value!r} is invalid: {fix}")


class ResultsIOError(CoorgraspError):
    """Reading or writing a results folder failed (disk full, file too large, no permission,
    a folder where a file should be). The message names the path and what to do; the rows
    already written are kept and rerunning the command resumes."""

    def __init__(self, path, message: str):
        self.path = str(path)
        super().__init__(f"{path}: {message}")


class UnknownName(CoorgraspError, KeyError):
    """A name (method, hand, joint, body) is not one of the known ones."""

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = sorted(valid)
        super().__init__(
            f"unknown {kind} {name!r}; valid {kind}s are: {', '.join(self.valid)}"
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return self.args[0]


class SolverFailure(CoorgraspError, RuntimeError):
    """A program could not be solved and the failure policy says to stop.

    Raised only under `solver.failure_policy: fail_episode`; the default policy
    keeps going and reports the status instead.
    """

    def __init__(self, program: str, status: str, detail: str = ""):
        self.program = program
        self.status = status
        msg = f"{program} program failed with status {status}"
        if detail:
            msg += f" ({detail})"
        msg += (
            "; set solver.failure_policy to 'apply_candidate' or 'hold' to keep "
            "the episode running"
        )
        super().__init__(msg)


class MissingPlan(CoorgraspError, RuntimeError):
    """A controller was run before it was given a grasp plan."""

    def __init__(self):
        super().__init__(
            "the controller has no grasp plan: call SetGraspPlan(diagram, root_context, plan) "
            "or pass plan= to MakeGraspController (Python controllers: reset(plan)) first")


class DecompositionFailed(CoorgraspError, RuntimeError):
    """CoACD crashed, timed out or returned no pieces for a mesh (the message says what to
    try: another threshold or seed, or the set meshes_hull:DIR)."""
