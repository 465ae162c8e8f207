"""The systems that compute a method's next command in the phases they own.

`CommandSystem` is the shared shape: at stage 2 of a tick whose supervised
phase it owns, it decides the next Command and keeps it in abstract state; its
outputs read that state (no solve ever happens in an output calc). Before its
first decision it holds the last command. Every Command carries the tick it
answers, so a reader can tell this tick's from an older one.

`PhaseCommandSystem` runs a method's command law (`controller.command`) in
every phase: open loop, feedback control, or any method without MPC stages.
The MPC methods get one system per stage instead (`mpc_systems.py`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from coorgrasp_drake.controllers.base import Command, Observation
from coorgrasp_drake.controllers.phased import PhasedController, Supervision, stamped
from coorgrasp_drake.guiding_path import GuidingPath
from coorgrasp_drake.phases import GraspPhase
from coorgrasp_drake.systems.control_clock import COMMAND, ControlClock
from coorgrasp_drake.systems.controller_inputs import ObservationPorts
from coorgrasp_drake.systems.frozen_value import FrozenValue, frozen

COMMAND_PHASES = (GraspPhase.APPROACH, GraspPhase.GRASP)


# (supervision, observation, path, u_prev) -> this tick's Command in an owned phase.
Decide = Callable[[Supervision, Observation, GuidingPath, np.ndarray], Command]


class CommandSystem(LeafSystem):
    """Input ports: contacts, measured_position, last_command, path, last_step, supervision.
    Output ports: command ((n,) next q_d), status (abstract Command, or None before the first
    decision). `decide` computes the Command of a tick in an owned phase."""

    def __init__(self, controller: PhasedController, phases: Iterable[GraspPhase],
                 clock: ControlClock, decide: Decide, kinematics=None):
        super().__init__()
        self._controller = controller
        self._decide = decide
        self._phases = frozenset(phases)
        n = controller.robot.num_joints
        self.inputs = ObservationPorts(self, n, clock, kinematics)
        self.last_step_port = self.DeclareVectorInputPort("last_step", n)
        self.supervision_port = self.DeclareAbstractInputPort(
            "supervision", AbstractValue.Make(Supervision(GraspPhase.APPROACH)))
        self._state = self.DeclareAbstractState(frozen(None))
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
        """The last decided Command (its `tick` says when), or None."""
        return context.get_abstract_state(self._state).get_value().value

    def _update(self, context, state):
        supervision: Supervision = self.supervision_port.Eval(context)
        if supervision.finished or supervision.phase not in self._phases:
            return
        observation = self.inputs.observation(context)
        command = self._decide(supervision, observation, self.inputs.path_value(context),
                               np.asarray(self.last_step_port.Eval(context)))
        state.get_mutable_abstract_state(self._state).set_value(
            FrozenValue(stamped(command, observation.tick)))

    def _calc_command(self, context, output):
        command = self.last(context)
        output.SetFromVector(command.q_d if command is not None
                             else self.inputs.last_command.Eval(context))


class PhaseCommandSystem(CommandSystem):
    """A method's command law (`controller.command`) in the approach and grasp phases."""

    def __init__(self, controller: PhasedController, clock: ControlClock, kinematics=None):
        super().__init__(controller, COMMAND_PHASES, clock, controller.command, kinematics)
