"""How a control-rate command becomes plant-rate targets, and the lift after grasping.

Shared by the Drake systems (CommandInterpolator, LiftSequencer) and the MuJoCo
harness, so both engines execute commands identically (reference 1.4-1.5):

- Between ticks, the joint target moves from the previous command to the new
  one in `substeps` equal stairs (start excluded): 5 stairs of 20 ms at 10 Hz.
- The lift adds `height` to the arm's z-slide command in equal stairs, one per
  control tick, over `duration`; the hand command stays frozen.

No `from __future__ import annotations` here: LiftConfig is loaded from YAML.
"""

import dataclasses as dc

import numpy as np


def staircase(q_prev: np.ndarray, q_cur: np.ndarray, elapsed: float, period: float,
              substeps: int) -> np.ndarray:
    """Target `elapsed` s after the tick that commanded q_cur (q_prev before it)."""
    stair = min(int(np.floor(elapsed / period * substeps + 1e-9)) + 1, substeps)
    return q_prev + (q_cur - q_prev) * (stair / substeps)


@dc.dataclass
class LiftConfig:
    """The lift after the grasp (paper: 0.2 m in 2 s, no hold). YAML-loadable."""

    height: float = 0.2  # m, added to the arm z-slide command
    duration: float = 2.0  # s
    hold: float = 0.0  # s at the top before the episode ends


def lift_target(q_base: np.ndarray, z_index: int, elapsed: float, period: float,
                config: LiftConfig) -> np.ndarray:
    """Command `elapsed` s into the lift: z rises one stair per control tick."""
    ticks = max(int(round(config.duration / period)), 1)
    stair = min(int(np.floor(elapsed / period + 1e-9)) + 1, ticks)
    q = np.array(q_base, dtype=float)
    q[z_index] += config.height * stair / ticks
    return q
