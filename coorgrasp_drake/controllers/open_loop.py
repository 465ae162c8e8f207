"""Open-loop execution: command the guiding path waypoint by waypoint (reference 4, 'op').

No feedback and no early stop: L ticks (4 s at the paper's rates), the arm
following its own path from the grasp to the squeeze pose, then the lift.
"""

from __future__ import annotations

import numpy as np

from coorgrasp_drake.config import ControllerConfig
from coorgrasp_drake.controllers.base import Command, Observation
from coorgrasp_drake.guiding_path import GuidingPath, prepare_poses
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.plan import GraspPlan
from coorgrasp_drake.robot import HandArmParams


class OpenLoopController:
    name = "open_loop"

    def __init__(self, robot: HandArmParams, config: ControllerConfig | None = None):
        self.robot = robot
        self.config = (config or ControllerConfig()).validate()
        self.path: GuidingPath | None = None

    def reset(self, plan: GraspPlan) -> np.ndarray:
        poses = prepare_poses(plan, self.robot, self.config.path)
        self.path = GuidingPath.from_poses(poses, self.config.path)
        return poses.q_start.copy()

    def step(self, observation: Observation) -> Command:
        if self.path is None:
            raise RuntimeError("call reset(plan) before step()")
        k = observation.tick
        phase = GraspPhase.APPROACH if k < self.path.num_approach else GraspPhase.GRASP
        if k >= len(self.path):
            return Command(observation.q_d.copy(), phase, finished=True)
        return Command(self.path.target(k).copy(), phase)
