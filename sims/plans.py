"""Where an episode's plan comes from: a file, the authors' dgn_subset, or a computed demo.

`resolve_plan(scenario)` reads `scenario.plan`:
  ""                   the hand's demo plan (built-in hand: a top grasp of a 6x6x8 cm box)
  "dgn:<hand>:<i>"     grasp i of ../shared/benchmarks/dgn_subset/grasps/<hand>.jsonl
  anything else        a coorgrasp JSON plan file (coorgrasp_drake.plan_io)

`builtin_top_grasp` computes the built-in hand's plan in closed form from its
finger geometry (models/builtin_hand.xml): the palm centred above the object,
both flexion joints of every finger at the angle where the distal capsule just
touches the object's side (the grasp pose), opened by 0.18 rad at the knuckles
and 0.1 rad at the distal joints (pre-grasp; the controller extrapolates it 3x,
which clears a 2 cm position error) and closed by 0.15 rad (squeeze).
"""

from __future__ import annotations

import pathlib

import numpy as np
from scipy.optimize import brentq

from coorgrasp_drake.data_paths import dgn_root
from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.plan import GraspPlan
from coorgrasp_drake.plan_io import ObjectDescription, PlannedGrasp, load_plan, read_dgn_jsonl

# Built-in hand geometry (models/builtin_hand.xml), m.
_MCP_X = 0.045  # finger and thumb knuckles at +-x from the palm centre
_KNUCKLE_DROP = 0.01  # knuckles below the palm centre
_PROXIMAL, _DISTAL, _TIP_RADIUS = 0.045, 0.035, 0.008
_BUILTIN_HAND_JOINTS = ("f1_mcp", "f1_pip", "f2_mcp", "f2_pip", "th_rot", "th_mcp", "th_pip")
ARM_JOINTS = ("dummy_TransXJ", "dummy_TransYJ", "dummy_TransZJ",
              "dummy_RotXJ", "dummy_RotYJ", "dummy_RotZJ")


def _tip_reach(theta: float) -> float:
    """How far towards the palm centre the distal capsule reaches at flexion theta (both joints)."""
    return _PROXIMAL * np.sin(theta) + _DISTAL * np.sin(2 * theta) + _TIP_RADIUS


def _tip_drop(theta: float) -> float:
    """Depth of the distal tip below the knuckle at flexion theta."""
    return _PROXIMAL * np.cos(theta) + _DISTAL * np.cos(2 * theta)


def builtin_top_grasp(description: ObjectDescription | None = None, xy=(0.6, 0.0),
                      opening: tuple[float, float] = (0.18, 0.1), closing: float = 0.15
                      ) -> PlannedGrasp:
    """A top grasp of a box, cylinder (upright) or sphere on the table for the built-in hand."""
    description = description or ObjectDescription("box", (0.06, 0.06, 0.08), name="box_6x6x8")
    size = description.size
    if description.shape == "box":
        half_width, height = size[0] / 2, size[2]
    elif description.shape in ("cylinder", "capsule"):
        half_width = size[0]
        height = size[1] + (2 * size[0] if description.shape == "capsule" else 0.0)
    elif description.shape == "sphere":
        half_width, height = size[0], 2 * size[0]
    else:
        raise InvalidInput(f"builtin_top_grasp plans boxes, cylinders, capsules and spheres, "
                           f"not {description.shape!r}")
    gap = _MCP_X - half_width  # what the fingertip must travel inwards
    if not 0 < gap < _tip_reach(1.2):
        raise InvalidInput(f"a {2 * half_width * 100:.1f} cm wide object does not fit the "
                           "built-in hand (1 to 8 cm)")
    theta = brentq(lambda t: _tip_reach(t) - gap, -0.5, 1.2)
    palm_z = 0.5 * height + _KNUCKLE_DROP + _tip_drop(theta) - _TIP_RADIUS
    arm = np.array([xy[0], xy[1], palm_z, 0.0, 0.0, 0.0])

    def pose(knuckle, distal):
        return np.r_[arm, [knuckle, distal, knuckle, distal, 0.0, knuckle, distal]]

    plan = GraspPlan(ARM_JOINTS + _BUILTIN_HAND_JOINTS,
                     pose(theta - opening[0], theta - opening[1]), pose(theta, theta),
                     pose(theta + closing, theta + closing),
                     name=f"builtin_top_{description.name or 'object'}")
    object_pose = np.array([xy[0], xy[1], 0.5 * height, 1.0, 0.0, 0.0, 0.0])
    return PlannedGrasp(plan, "builtin", description, object_pose, 1.0, source="computed")


def dgn_grasps(hand: str, root: str = "") -> list[PlannedGrasp]:
    """Every dgn_subset grasp of `hand` (shadow, allegro, leap_tac3d)."""
    path = dgn_root(root) / "grasps" / f"{hand}.jsonl"
    if not path.is_file():
        raise InvalidInput(f"no dgn_subset grasps for hand {hand!r} ({path} missing); "
                           "the subset has shadow, allegro and leap_tac3d")
    return list(read_dgn_jsonl(path, hand))


def resolve_plan(scenario) -> PlannedGrasp:
    """The PlannedGrasp that `scenario.plan` names (see the module docstring)."""
    plan = scenario.plan
    if not plan:
        if scenario.hand == "builtin":
            return builtin_top_grasp()
        return dgn_grasps(scenario.hand, scenario.dgn_root)[0]
    if plan.startswith("dgn:"):
        try:
            _, hand, index = plan.split(":")
            grasps = dgn_grasps(hand, scenario.dgn_root)
            return grasps[int(index)]
        except (ValueError, IndexError):
            raise InvalidInput(f"plan {plan!r}: use dgn:<hand>:<index>, index 0..12") from None
    path = pathlib.Path(plan)
    if not path.is_file():
        raise InvalidInput(f"plan file {plan!r} not found; give a coorgrasp JSON plan, "
                           "dgn:<hand>:<index>, or leave plan empty for the demo")
    return load_plan(path)
