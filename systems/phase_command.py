"""PhaseCommand: the next command of one method in the phases it owns.

The base of ApproachMpc, GraspMpc and the baseline command systems. At stage 2
of a tick whose supervised phase it owns, it calls the controller's `command`
(for the MPCs: build the tick, update the kept program, solve, apply the
failure policy) and keeps the resulting Command in abstract state; its outputs
read that state (no solve ever happens in an output calc). Before its first
solve it holds the last command.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from coorgrasp_drake.controllers.base import Command
from coorgrasp_drake.controllers.phased import PhasedController, Supervision
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.systems.control_clock import COMMAND, ControlClock
from coorgrasp_drake.systems.controller_inputs import ObservationPorts


class PhaseCommand(LeafSystem):
    """Input ports: contacts, measured_position, last_command, path, last_step, supervision.
    Output ports: command ((n,) next q_d), status (abstract Command, or None before the first
    solve)."""

    def __init__(self, controller: PhasedController, phases: Iterable[GraspPhase],
                 clock: ControlClock, kinematics=None):
        super().__init__()
        self._controller = controller
        self._phases = frozenset(phases)
        n = controller.robot.num_joints
        self.inputs = ObservationPorts(self, n, clock, kinematics)
        self.last_step_port = self.DeclareVectorInputPort("last_step", n)
        self.supervision_port = self.DeclareAbstractInputPort(
            "supervision", AbstractValue.Make(Supervision(GraspPhase.APPROACH)))
        self._state = self.DeclareAbstractState(AbstractValue.Make(None))
        self.DeclarePeriodicUnrestrictedUpdateEvent(clock.period, clock.offset(COMMAND),
                                                    self._update)
        self.command_port = self.DeclareVectorOutputPort(
            "command", n, self._calc_command,
            prerequisites_of_calc={self.abstract_state_ticket(self._state),
                                   self.inputs.last_command.ticket()})
        self.status_port = self.DeclareAbstractOutputPort(
            "status", lambda: AbstractValue.Make(None),
            lambda context, out: out.set_value(self.last(context)),
            prerequisites_of_calc={self.abstract_state_ticket(self._state)})

    def last(self, context) -> Command | None:
        return context.get_abstract_state(self._state).get_value()

    def _update(self, context, state):
        supervision: Supervision = self.supervision_port.Eval(context)
        if supervision.finished or supervision.phase not in self._phases:
            return
        command = self._controller.command(
            supervision, self.inputs.observation(context), self.inputs.path_value(context),
            np.asarray(self.last_step_port.Eval(context)))
        state.get_mutable_abstract_state(self._state).set_value(command)

    def _calc_command(self, context, output):
        command = self.last(context)
        output.SetFromVector(command.q_d if command is not None
                             else self.inputs.last_command.Eval(context))
