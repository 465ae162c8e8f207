"""GraspMpc: the grasp-phase MPC of 'ours' (and its ablations) as a Drake system."""

from coorgrasp_drake.controllers.ours import CoorGraspController
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.systems.control_clock import ControlClock
from coorgrasp_drake.systems.phase_command import PhaseCommand


class GraspMpc(PhaseCommand):
    """Solves the grasp program at the ticks the supervisor says 'grasp'."""

    def __init__(self, controller: CoorGraspController, clock: ControlClock, kinematics):
        super().__init__(controller, (GraspPhase.GRASP,), clock, kinematics)
