"""CommandInterpolator: control-rate commands to plant-rate joint targets.

At stage 4 of each tick it latches the new command (q_prev <- q_cur <- command);
between ticks its desired_position steps from q_prev to q_cur in `substeps`
equal stairs (coorgrasp_drake.execution.staircase), as the reference executes
its 10 Hz actions at 50 Hz. It is initialized from the path's start command.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import LeafSystem

from coorgrasp_drake.exceptions import MissingPlan
from coorgrasp_drake.execution import staircase
from coorgrasp_drake.systems.control_clock import INTERPOLATE, ControlClock


class CommandInterpolator(LeafSystem):
    """Input ports: command, path. Output ports: desired_position (plant rate, (n,)),
    last_command (q_cur), last_step (q_cur - q_prev)."""

    def __init__(self, n: int, clock: ControlClock, substeps: int = 5):
        super().__init__()
        self._n = n
        self._clock = clock
        self._substeps = substeps
        self.command_port = self.DeclareVectorInputPort("command", n)
        self.path_port = self.DeclareAbstractInputPort("path", AbstractValue.Make(None))
        self._state = self.DeclareDiscreteState(2 * n)  # [q_prev; q_cur]
        self.DeclarePeriodicDiscreteUpdateEvent(clock.period, clock.offset(INTERPOLATE),
                                                self._latch)
        self.DeclareInitializationDiscreteUpdateEvent(self._initialize)
        ticket = {self.discrete_state_ticket(self._state)}
        self.desired_position_port = self.DeclareVectorOutputPort(
            "desired_position", n, self._calc_desired,
            prerequisites_of_calc=ticket | {self.time_ticket()})
        self.last_command_port = self.DeclareVectorOutputPort(
            "last_command", n, lambda c, out: out.SetFromVector(self._pair(c)[1]),
            prerequisites_of_calc=ticket)
        self.last_step_port = self.DeclareVectorOutputPort(
            "last_step", n, lambda c, out: out.SetFromVector(self._pair(c)[1] - self._pair(c)[0]),
            prerequisites_of_calc=ticket)

    def _pair(self, context) -> tuple[np.ndarray, np.ndarray]:
        x = context.get_discrete_state(self._state).value()
        return x[: self._n], x[self._n :]

    def _initialize(self, context, discrete_state):
        path = self.path_port.Eval(context)
        if path is None:
            raise MissingPlan()
        discrete_state.set_value(self._state, np.r_[path.start, path.start])

    def _latch(self, context, discrete_state):
        _, q_cur = self._pair(context)
        discrete_state.set_value(self._state, np.r_[q_cur, self.command_port.Eval(context)])

    def _calc_desired(self, context, output):
        q_prev, q_cur = self._pair(context)
        latched = self._clock.tick_start(context.get_time()) + self._clock.offset(INTERPOLATE)
        elapsed = context.get_time() - latched
        if elapsed < 0:  # between the tick's start and the latch: the previous stair
            elapsed += self._clock.period
        output.SetFromVector(staircase(q_prev, q_cur, elapsed, self._clock.period,
                                       self._substeps))
