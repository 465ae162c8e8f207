"""CoorGrasp: the paper's tactile MPC, and its 'without arm motion' ablation.

Every tick (reference 3.3): evaluate the balance criterion on the measured
contacts, pick the phase, schedule the desired total normal force, stop when
the path is done and the grip is firm (sum f_n > F_ub) or at the hard limit,
else solve the phase's MPC and step the command by its u.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from coorgrasp_drake.approach_mpc import ApproachMpc
from coorgrasp_drake.balance import BalanceCriterion
from coorgrasp_drake.config import ControllerConfig
from coorgrasp_drake.controllers.base import Command, Observation
from coorgrasp_drake.controllers.mpc_inputs import MpcInputs
from coorgrasp_drake.grasp_mpc import GraspMpc
from coorgrasp_drake.guiding_path import GuidingPath, prepare_poses
from coorgrasp_drake.phases import GraspPhase, PhaseState, desired_force, force_step, next_phase
from coorgrasp_drake.plan import GraspPlan
from coorgrasp_drake.robot import HandArmParams


@dc.dataclass
class MpcControllerState:
    """Everything that changes between ticks (kept in the Context by the Drake systems)."""

    phase: PhaseState
    u_prev: np.ndarray


class CoorGraspController:
    """The paper's method ('ours'); `arm_motion=False` in the config gives 'no_arm'."""

    name = "ours"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        self.robot = robot
        self.config = (config or ControllerConfig()).validate()
        c = self.config
        self.inputs = MpcInputs(robot, c)
        self.criterion = BalanceCriterion(
            c.phase.balance_mu, friction_cone=c.solver.friction_cone,
            pyramid_faces=c.solver.pyramid_faces, normalized=c.phase.balance_normalized,
            solver=c.solver.name)
        self.approach = ApproachMpc(c.approach, c.solver, robot.num_arm, robot.joint_names)
        self.grasp = self._make_grasp_mpc()
        self.path: GuidingPath | None = None
        self.state: MpcControllerState | None = None

    def _make_grasp_mpc(self) -> GraspMpc:
        c = self.config
        return GraspMpc(c.grasp, c.solver, self.robot.num_arm, self.robot.joint_names)

    # -- schedule ------------------------------------------------------------
    @property
    def approach_force_step(self) -> float:
        """dF of the approach schedule, N per tick."""
        return force_step(self.robot.final_force, self.path.num_grasp)

    @property
    def grasp_force_step(self) -> float:
        return force_step(self.robot.final_force, self.path.num_grasp)

    @property
    def max_ticks(self) -> int:
        return int(self.config.phase.max_duration_factor * len(self.path))

    def is_done(self, observation: Observation) -> bool:
        """Firm grip after the path, or the hard limit (checked before acting)."""
        k = observation.tick
        firm = observation.normal_force_sum > self.robot.final_force
        return (k >= len(self.path) and firm) or k >= self.max_ticks

    # -- Controller ----------------------------------------------------------
    def reset(self, plan: GraspPlan) -> np.ndarray:
        poses = prepare_poses(plan, self.robot, self.config.path)
        self.path = GuidingPath.from_poses(poses, self.config.path)
        self.state = MpcControllerState(
            PhaseState(GraspPhase.APPROACH, self.config.phase.approach_force),
            np.zeros(self.robot.num_joints))
        return poses.q_start.copy()

    def step(self, observation: Observation) -> Command:
        if self.path is None or self.state is None:
            raise RuntimeError("call reset(plan) before step()")
        state = self.state
        k = observation.tick
        f_sum = observation.normal_force_sum
        balance = self.criterion.evaluate(observation.contacts)
        phase = next_phase(state.phase.phase, balance.metric, k, len(self.path),
                           self.config.phase)
        step_size = self.approach_force_step if phase == GraspPhase.APPROACH \
            else self.grasp_force_step
        F = desired_force(phase, f_sum, state.phase.desired_force, self.robot.final_force,
                          step_size, self.config.phase)
        if self.is_done(observation):
            self.state = dc.replace(state, phase=PhaseState(phase, F, True))
            return Command(observation.q_d.copy(), phase, True, F, balance.metric,
                           balance_time=balance.solve_time)
        q_ref = self.path.target(k)
        if phase == GraspPhase.APPROACH:
            arm = self.config.approach.arm_motion
            tick = self.inputs.tick(observation, q_ref, state.u_prev, F, freeze_arm=not arm,
                                    use_palm=arm, hand_only_model=False)
            solution = self.approach.solve(tick)
            program = "approach"
        else:
            tick = self.grasp_tick(observation, q_ref, F)
            solution = self.grasp.solve(tick)
            program = "grasp"
        u = self.inputs.apply_policy(solution, tick, program)
        self.state = MpcControllerState(PhaseState(phase, F, False), u)
        return Command(observation.q_d + u, phase, False, F, balance.metric, solution.status,
                       solution.qp.solve_time, balance.solve_time, solution.f, solution.costs)

    def grasp_tick(self, observation: Observation, q_ref: np.ndarray, force: float):
        return self.inputs.tick(observation, q_ref, self.state.u_prev, force, freeze_arm=True,
                                use_palm=False, hand_only_model=self.config.grasp.hand_only_model,
                                grasp=True)


class NoArmController(CoorGraspController):
    """Ablation 'without arm motion': the arm stays frozen while approaching too."""

    name = "no_arm"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        config = dc.replace(config or ControllerConfig())
        config.approach = dc.replace(config.approach, arm_motion=False)
        super().__init__(robot, config)
