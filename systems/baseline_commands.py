"""The open-loop and feedback-control baselines as Drake systems (one command law each)."""

from coorgrasp_drake.controllers.feedback import FeedbackController
from coorgrasp_drake.controllers.open_loop import OpenLoopController
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.systems.control_clock import ControlClock
from coorgrasp_drake.systems.phase_command import PhaseCommand

BOTH_PHASES = (GraspPhase.APPROACH, GraspPhase.GRASP)


class OpenLoopCommand(PhaseCommand):
    """Commands the guiding path waypoint of every tick."""

    def __init__(self, controller: OpenLoopController, clock: ControlClock, kinematics=None):
        super().__init__(controller, BOTH_PHASES, clock, kinematics)


class FeedbackCommand(PhaseCommand):
    """The per-finger position/force law of the feedback-control baseline."""

    def __init__(self, controller: FeedbackController, clock: ControlClock, kinematics):
        super().__init__(controller, BOTH_PHASES, clock, kinematics)
