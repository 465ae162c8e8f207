"""Feedback control baseline: position control until contact, then per-finger force control.

The paper's per-finger law (Sec. V 'Baselines', reference 4 'bs1'), on the hand
joints with the arm held at its start command:

    q_h <- q_h + W (q_bar_h - q_h) + alpha K_p,h^-1 J_h(q)^T (f_d - f)

W is 1 on joints that move no touching link (track the path) and 0 on the
others (force control only); f_d = [F_single, 0, 0] per contact; alpha =
min(alpha_max, 1 / (L - k_wp)) grows from 1/L to alpha_max at the path's end.
Runs 1.2 L ticks, no termination test.
"""

from __future__ import annotations

import numpy as np

from coorgrasp_drake.config import ControllerConfig
from coorgrasp_drake.contact import stacked_forces
from coorgrasp_drake.controllers.base import Command, Observation
from coorgrasp_drake.controllers.mpc_inputs import MpcInputs
from coorgrasp_drake.guiding_path import GuidingPath, prepare_poses
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.plan import GraspPlan
from coorgrasp_drake.robot import HandArmParams


def force_gain_schedule(tick_index: int, path_length: int, alpha_max: float) -> float:
    """alpha = min(alpha_max, 1 / (L - k_wp)); k_wp is the clamped waypoint index."""
    return min(alpha_max, 1.0 / (path_length - tick_index))


class FeedbackController:
    name = "feedback"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        self.robot = robot
        self.config = (config or ControllerConfig()).validate()
        self.inputs = MpcInputs(robot, self.config)
        self.path: GuidingPath | None = None
        self.q_arm: np.ndarray | None = None

    @property
    def max_ticks(self) -> int:
        return int(self.config.baselines.feedback_duration_factor * len(self.path))

    def reset(self, plan: GraspPlan) -> np.ndarray:
        poses = prepare_poses(plan, self.robot, self.config.path)
        self.path = GuidingPath.from_poses(poses, self.config.path)
        self.q_arm = poses.q_start[self.robot.arm].copy()
        return poses.q_start.copy()

    def step(self, observation: Observation) -> Command:
        if self.path is None:
            raise RuntimeError("call reset(plan) before step()")
        k = observation.tick
        has_contact = bool(observation.contacts)
        phase = GraspPhase.GRASP if has_contact else GraspPhase.APPROACH
        if k >= self.max_ticks:
            return Command(observation.q_d.copy(), phase, finished=True)
        robot = self.robot
        hand = robot.hand
        q_d = observation.q_d.copy()
        q_ref = self.path.target(k)
        J_q, _ = self.inputs.jacobians(observation)
        in_contact = self.inputs.in_contact_joints(J_q)[hand]
        q_h = q_d[hand]
        update = np.where(in_contact, 0.0, q_ref[hand] - q_h)
        if has_contact:
            alpha = force_gain_schedule(self.path.index(k), len(self.path),
                                        self.config.baselines.alpha_max)
            f_d = np.tile([robot.contact_force, 0.0, 0.0], len(observation.contacts))
            error = f_d - stacked_forces(observation.contacts)
            update = update + alpha * (J_q[:, hand].T @ error) / robot.kp[hand]
        q_d[hand] = q_h + update
        q_d[robot.arm] = self.q_arm
        return Command(q_d, phase)
