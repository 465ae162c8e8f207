"""ApproachMpcSystem and GraspMpcSystem: the MPC stages of 'ours' and its ablations.

Each system owns its stage's program (`coorgrasp_drake.ApproachMpc` or
`GraspMpc`, built once per contact count and updated every tick): at stage 2
of a tick in its phase it builds the tick's numbers from the observation
(`MpcStage.make_tick`), solves its program, and turns the solution into the
Command (`stage_command`: the failure policy decides what a rejected solve
applies).
"""

from __future__ import annotations

from coorgrasp_drake.controllers.ours import CoorGraspController, MpcStage
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.systems.control_clock import ControlClock
from coorgrasp_drake.systems.phase_command import CommandSystem


class MpcSystem(CommandSystem):
    """One MPC stage of `controller` as a system; `program` is the object it solves."""

    def __init__(self, controller: CoorGraspController, stage: MpcStage, clock: ControlClock,
                 kinematics):
        super().__init__(controller, (stage.phase,), clock, self._solve_stage, kinematics)
        self.stage = stage
        self.program = stage.program

    def _solve_stage(self, supervision, observation, path, u_prev):
        """The stage's MPC tick, solved, as a Command."""
        tick = self.stage.make_tick(supervision, observation, path, u_prev)
        solution = self.program.solve(tick)
        return self._controller.stage_command(self.stage, tick, solution, supervision,
                                              observation)


class ApproachMpcSystem(MpcSystem):
    """The approach program (paper eqs. 9-12) at the ticks the supervisor says 'approach'."""

    def __init__(self, controller: CoorGraspController, clock: ControlClock, kinematics):
        super().__init__(controller, controller.stages[GraspPhase.APPROACH], clock, kinematics)


class GraspMpcSystem(MpcSystem):
    """The grasp program (paper eqs. 13-19) at the ticks the supervisor says 'grasp'."""

    def __init__(self, controller: CoorGraspController, clock: ControlClock, kinematics):
        super().__init__(controller, controller.stages[GraspPhase.GRASP], clock, kinematics)


MPC_SYSTEMS = {GraspPhase.APPROACH: ApproachMpcSystem, GraspPhase.GRASP: GraspMpcSystem}
