"""The input ports every controller stage reads, declared and evaluated in one place."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import Context, LeafSystem

from coorgrasp_drake.controllers.base import Observation
from coorgrasp_drake.exceptions import MissingPlan
from coorgrasp_drake.kinematics import GraspKinematics
from coorgrasp_drake.systems.control_clock import ControlClock


class ObservationPorts:
    """Declares contacts, measured_position, last_command and path inputs on `system`."""

    def __init__(self, system: LeafSystem, n: int, clock: ControlClock,
                 kinematics: GraspKinematics | None):
        self.clock = clock
        self.kinematics = kinematics
        self.contacts = system.DeclareAbstractInputPort("contacts", AbstractValue.Make(()))
        self.measured_position = system.DeclareVectorInputPort("measured_position", n)
        self.last_command = system.DeclareVectorInputPort("last_command", n)
        self.path = system.DeclareAbstractInputPort("path", AbstractValue.Make(None))

    def observation(self, context: Context) -> Observation:
        return Observation(
            np.asarray(self.measured_position.Eval(context)),
            np.asarray(self.last_command.Eval(context)),
            self.contacts.Eval(context), self.clock.tick(context.get_time()), self.kinematics)

    def path_value(self, context: Context):
        path = self.path.Eval(context)
        if path is None:
            raise MissingPlan()
        return path
