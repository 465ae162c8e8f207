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
from coorgrasp_drake.controllers.phased import PhasedController, Supervision
from coorgrasp_drake.grasp_mpc import GraspMpc
from coorgrasp_drake.guiding_path import GuidingPath
from coorgrasp_drake.mpc_tick import MpcTick
from coorgrasp_drake.phases import GraspPhase, PhaseState, desired_force, force_step, next_phase
from coorgrasp_drake.robot import HandArmParams


class CoorGraspController(PhasedController):
    """The paper's method ('ours'); `approach.arm_motion: false` gives 'no_arm'."""

    name = "ours"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        super().__init__(robot, config)
        c = self.config
        self.inputs = MpcInputs(robot, c)
        self.criterion = BalanceCriterion(
            c.phase.balance_mu, friction_cone=c.solver.friction_cone,
            pyramid_faces=c.solver.pyramid_faces, normalized=c.phase.balance_normalized,
            solver=c.solver.name)
        self.approach = ApproachMpc(c.approach, c.solver, robot.num_arm, robot.joint_names)
        self.grasp = self._make_grasp_mpc()

    def _make_grasp_mpc(self) -> GraspMpc:
        c = self.config
        return GraspMpc(c.grasp, c.solver, self.robot.num_arm, self.robot.joint_names)

    # -- schedule (overridden by the independent-forces baseline) -----------------
    def approach_force_step(self, path: GuidingPath) -> float:
        """dF of the approach schedule, N per tick."""
        return force_step(self.robot.final_force, path.num_grasp)

    def grasp_force_step(self, path: GuidingPath) -> float:
        return force_step(self.robot.final_force, path.num_grasp)

    def max_ticks(self, path: GuidingPath) -> int:
        return int(self.config.phase.max_duration_factor * len(path))

    def is_firm(self, observation: Observation) -> bool:
        """Grip firm enough to lift: sum of normal forces above F_ub."""
        return observation.normal_force_sum > self.robot.final_force

    # -- PhasedController -------------------------------------------------------
    def supervise(self, state: PhaseState, observation: Observation, path: GuidingPath
                  ) -> tuple[Supervision, PhaseState]:
        k = observation.tick
        balance = self.criterion.evaluate(observation.contacts)
        phase = next_phase(state.phase, balance.metric, k, len(path), self.config.phase)
        step = (self.approach_force_step if phase == GraspPhase.APPROACH
                else self.grasp_force_step)(path)
        force = desired_force(phase, observation.normal_force_sum, state.desired_force,
                              self.robot.final_force, step, self.config.phase)
        finished = (k >= len(path) and self.is_firm(observation)) or k >= self.max_ticks(path)
        supervision = Supervision(GraspPhase.LIFT if finished else phase, force, balance.metric,
                                  balance.solve_time, finished)
        return supervision, PhaseState(phase, force, finished)

    def command(self, supervision: Supervision, observation: Observation, path: GuidingPath,
                u_prev: np.ndarray) -> Command:
        q_ref = path.target(observation.tick)
        if supervision.phase == GraspPhase.APPROACH:
            arm = self.config.approach.arm_motion
            tick = self.inputs.tick(observation, q_ref, u_prev, supervision.desired_force,
                                    freeze_arm=not arm, use_palm=arm, hand_only_model=False)
            solution = self.approach.solve(tick)
            program = "approach"
        else:
            tick = self.grasp_tick(observation, q_ref, u_prev, supervision.desired_force, path)
            solution = self.grasp.solve(tick)
            program = "grasp"
        u = self.inputs.apply_policy(solution, tick, program)
        return Command(observation.q_d + u, supervision.phase, False, supervision.desired_force,
                       supervision.balance, solution.status, solution.qp.solve_time,
                       supervision.balance_time, solution.f, solution.costs)

    def grasp_tick(self, observation: Observation, q_ref: np.ndarray, u_prev: np.ndarray,
                   force: float, path: GuidingPath) -> MpcTick:
        return self.inputs.tick(observation, q_ref, u_prev, force, freeze_arm=True,
                                use_palm=False, hand_only_model=self.config.grasp.hand_only_model,
                                grasp=True)


class NoArmController(CoorGraspController):
    """Ablation 'without arm motion': the arm stays frozen while approaching too."""

    name = "no_arm"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        config = dc.replace(config or ControllerConfig())
        config.approach = dc.replace(config.approach, arm_motion=False)
        super().__init__(robot, config)
