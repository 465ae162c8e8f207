"""gdb script: count SAP Newton iterations per plant step of the program gdb runs.

    SAP_NEWTON_OUT=steps.json gdb -q -batch -x benchmarks/sap_newton_gdb.py --args python ...

Breakpoints that never stop count the calls of SapSolver<double>::SolveWithGuess (one per
discrete plant step with contact) and of SapSolver<double>::CalcSearchDirectionData (one per
Newton iteration); calls through the PLT stubs are skipped, so each call counts once. At exit
the per-step iteration counts are written as a JSON list to $SAP_NEWTON_OUT. Used by
bench_episode.py --newton, since pydrake does not expose SAP's statistics.
"""

import json
import os

import gdb  # noqa: F401 - provided by gdb itself

SAP = "drake::multibody::contact_solvers::internal::SapSolver<double>::"
steps: list[int] = []


def _real(breakpoint_) -> set[int]:
    """Addresses of the breakpoint's locations in the function itself (not its PLT stub)."""
    if getattr(breakpoint_, "real", None) is None:
        breakpoint_.real = {location.address for location in breakpoint_.locations
                            if not (location.function or "").endswith("@plt")}
    return breakpoint_.real


class Solve(gdb.Breakpoint):
    def stop(self):
        if gdb.selected_frame().pc() in _real(self):
            steps.append(0)
        return False


class NewtonIteration(gdb.Breakpoint):
    def stop(self):
        if steps and gdb.selected_frame().pc() in _real(self):
            steps[-1] += 1
        return False


def _write(_event):
    with open(os.environ.get("SAP_NEWTON_OUT", "sap_newton_steps.json"), "w") as stream:
        json.dump(steps, stream)


gdb.execute("set breakpoint pending on")
gdb.execute("set pagination off")
Solve(SAP + "SolveWithGuess")
NewtonIteration(SAP + "CalcSearchDirectionData")
gdb.events.exited.connect(_write)
gdb.execute("run")
