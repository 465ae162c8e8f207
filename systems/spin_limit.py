"""SpinLimit: caps a free body's angular speed so that a discrete plant's step stays stable.

Drake's discrete MultibodyPlant evaluates the gyroscopic torque -w x (I w) of a free body at
the start of each step (explicitly). At w dt above about 0.5 rad per step that update gains
energy every step: a body spinning free at 108 rad/s in a 10 ms plant reaches 1e5 rad/s
within 30 steps with no contact at all (60 rad/s drifts 60 -> 76; at 5 ms, 108 -> 130), and
then SceneGraph meets non-finite poses. A body knocked out of a hand and tumbling can reach
such speeds. Physics engines made for large steps cap the angular speed for this reason
(PhysX's maxAngularVelocity); SpinLimit does the same for one body of the plant.

Its output is a generalized-force vector for the plant's `applied_generalized_force` input:
zero while |w_WB| <= max_speed, else the pure torque tau_W = -I_W (w - w_max) / dt that
brings the body's free-motion angular velocity back to max_speed along its own direction
(I_W: the rotational inertia about the centre of mass, in world). A grasped or resting object
turns at a few rad/s, so the cap changes nothing there.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RigidBody
from pydrake.systems.framework import BasicVector, LeafSystem

from coorgrasp_drake.exceptions import InvalidInput


class SpinLimit(LeafSystem):
    """Ports: input `body_state` (the body's model-instance state: q = qw qx qy qz x y z,
    v = w_WB v_WB, world frame); output `generalized_force` (plant.num_velocities())."""

    def __init__(self, plant: MultibodyPlant, body: RigidBody, max_speed: float):
        super().__init__()
        if not plant.is_finalized() or not body.is_floating_base_body():
            raise InvalidInput("SpinLimit needs a finalized plant and a floating body")
        if not (plant.time_step() > 0 and max_speed > 0 and np.isfinite(max_speed)):
            raise InvalidInput(f"SpinLimit needs a discrete plant and a finite max_speed > 0 "
                               f"rad/s (got {max_speed})")
        instance = body.model_instance()
        if plant.num_positions(instance) != 7 or plant.num_velocities(instance) != 6:
            raise InvalidInput("SpinLimit needs the body alone in its model instance")
        self.max_speed = float(max_speed)
        self._dt = plant.time_step()
        self._nv = plant.num_velocities()
        self._w_start = body.floating_velocities_start_in_v()  # w_WB first, then v_WB
        self._I_Bcm_B = body.default_spatial_inertia().Shift(
            body.default_com()).CalcRotationalInertia().CopyToFullMatrix3()
        self.body_state_port = self.DeclareVectorInputPort("body_state", 13)
        self.generalized_force_port = self.DeclareVectorOutputPort(
            "generalized_force", BasicVector(self._nv), self._calc,
            prerequisites_of_calc={self.body_state_port.ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        x = self.body_state_port.Eval(context)
        w_WB = x[7:10]
        speed = math.sqrt(float(w_WB @ w_WB))
        if not speed > self.max_speed:  # every step of a normal episode; also NaN, so that the
            output.SetZero()           # plant reports a diverged state where it arises
            return
        q_WB = x[0:4]
        R_WB = RotationMatrix(Quaternion(q_WB / np.linalg.norm(q_WB))).matrix()
        I_W = R_WB @ self._I_Bcm_B @ R_WB.T
        tau = np.zeros(self._nv)
        tau[self._w_start:self._w_start + 3] = -I_W @ (w_WB * (1.0 - self.max_speed / speed)) \
            / self._dt
        output.SetFromVector(tau)

