"""Drake LeafSystems wrapping the coorgrasp_drake core, and the controller sub-diagram.

Each system is thin: the math lives in coorgrasp_drake (controllers, programs,
execution); the systems keep every changing value in their Context and solve
only in periodic update events, in the stage order of `ControlClock`.
`SpinLimit` belongs to the simulated world (the station caps the object's spin
with it), not to the controller.
"""

from coorgrasp_drake.systems.command_interpolator import CommandInterpolator
from coorgrasp_drake.systems.control_clock import DEFAULT_STAGE_SPACING, ControlClock
from coorgrasp_drake.systems.controller_diagram import MakeGraspController, SetGraspPlan
from coorgrasp_drake.systems.guiding_path_source import GuidingPathSource
from coorgrasp_drake.systems.lift_sequencer import LiftSequencer
from coorgrasp_drake.systems.mpc_systems import ApproachMpcSystem, GraspMpcSystem, MpcSystem
from coorgrasp_drake.systems.phase_command import CommandSystem, PhaseCommandSystem
from coorgrasp_drake.systems.phase_supervisor import PhaseSupervisor
from coorgrasp_drake.systems.spin_limit import SpinLimit
from coorgrasp_drake.systems.tactile_estimator import TactileEstimator

__all__ = [
    "DEFAULT_STAGE_SPACING", "ApproachMpcSystem", "CommandInterpolator", "CommandSystem",
    "ControlClock", "GraspMpcSystem", "GuidingPathSource", "LiftSequencer",
    "MakeGraspController", "MpcSystem", "PhaseCommandSystem", "PhaseSupervisor",
    "SetGraspPlan", "SpinLimit", "TactileEstimator",
]
