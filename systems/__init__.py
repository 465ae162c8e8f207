"""Drake LeafSystems wrapping the coorgrasp_drake core, and the controller sub-diagram.

Each system is thin: the math lives in coorgrasp_drake (controllers, programs,
execution); the systems keep every changing value in their Context and solve
only in periodic update events, in the stage order of `ControlClock`.
"""

from coorgrasp_drake.systems.approach_mpc import ApproachMpc
from coorgrasp_drake.systems.baseline_commands import FeedbackCommand, OpenLoopCommand
from coorgrasp_drake.systems.command_interpolator import CommandInterpolator
from coorgrasp_drake.systems.control_clock import ControlClock
from coorgrasp_drake.systems.controller_diagram import MakeGraspController, SetGraspPlan
from coorgrasp_drake.systems.grasp_mpc import GraspMpc
from coorgrasp_drake.systems.guiding_path_source import GuidingPathSource
from coorgrasp_drake.systems.lift_sequencer import LiftSequencer
from coorgrasp_drake.systems.phase_command import PhaseCommand
from coorgrasp_drake.systems.phase_supervisor import PhaseSupervisor
from coorgrasp_drake.systems.tactile_estimator import TactileEstimator

__all__ = [
    "ApproachMpc", "CommandInterpolator", "ControlClock", "FeedbackCommand", "GraspMpc",
    "GuidingPathSource", "LiftSequencer", "MakeGraspController", "OpenLoopCommand",
    "PhaseCommand", "PhaseSupervisor", "SetGraspPlan", "TactileEstimator",
]
