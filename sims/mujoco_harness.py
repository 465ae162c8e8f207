"""run_mujoco_episode: one planned grasp executed in MuJoCo, as the authors evaluate it.

The cross-check harness for the Drake episode (`sims/episode.py`): the same
controllers (`make_controller`), the same command execution
(`coorgrasp_drake.execution`), the same tactile noise and the same metrics
(`evaluate_episode`), but the physics and the tactile readout of the
reference's MuJoCo evaluation (reference sections 1, 2 and 5):

Scene (built once per episode from a copy of `hand.mj_spec`):
  - global options set in code: timestep 4 ms, implicitfast, gravity off,
    elliptic cone, impratio 10, noslip_iterations 2 (Newton solver defaults),
    and multi-contact convex collision off, the default of the reference's
    MuJoCo 3.3.2 (MuJoCo 4 turns it on). With it on, the 13 dgn_subset grasps
    per hand no longer match the reference's start filter (Shadow grasp 0 and
    LEAP grasp 12 pass it: the force of one hull pair is split over several
    contacts) and open-loop position errors drift further from the
    reference's (Shadow: median 0.08 instead of 0.03 mm apart);
  - every geom condim 4, friction [0.6, 0.02, rolling unchanged]; every robot
    geom solimp [0.5, 0.99, 0.0001] and solref [0.005, 1] (object and table
    keep MuJoCo's defaults, so hand-object contacts mix the two);
  - the object (`add_object_to_mjspec`) at the plan's pose shifted by the
    perturbation and *not* lifted out of the table (MuJoCo pushes it out
    gently), and the table plane z = 0 on the world body; every robot body is
    excluded from contact with the world body (the hand passes through the
    table);
  - state: robot qpos = ctrl = the prepared pre-grasp (`controller.reset`),
    zero velocity, `mj_forward`.

Episode: the start filter (reference 1.4.3) on the initial contacts; then,
after it, the object's weight (0, 0, -g m) in `xfrc_applied` (MuJoCo never
clears it, so it acts in every `mj_step`); 10 Hz ticks that read the contacts
and joints *before* acting, step the controller, and execute the command as
`substeps` equal stairs over the period; once the controller is finished the
lift (`lift_target`: +0.2 m on the arm z slide, one stair per tick, hand
frozen), recording the object pose every tick, until the lift (and its hold)
is over. Runtime failures become a status, as in the Drake episode.

Tactile contacts (reference 2): every MuJoCo contact between a sensing body
and the object, no threshold, no aggregation. MuJoCo's contact frame has rows
[n, t1, t2] with n from geom1 to geom2, and `mj_contactForce` gives the force
on geom2 in that frame. With the hand as geom1 the frame R = [n t1 t2] and
force f are used as they are (n points into the object); with the hand as
geom2 the frame becomes R diag(-1, 1, -1) and the force diag(1, -1, 1) f: the
normal into the object, still right-handed, the same force on the object.
Contacts are sorted by (robot body, robot geom, object geom) names, then by
MuJoCo's order. As in the reference they are read right after `mj_step`,
i.e. from the collision pass at the start of the last step (4 ms old), and
the condim-4 torsional moment is not part of a Contact.

Validation (tests/test_mujoco_harness.py): open loop, where none of our
controller code acts, reproduces the reference's per-episode results on the
dgn_subset: all 39 statuses of Shadow, Allegro and LEAP-Tac3D, position errors
a median 0.03-0.07 mm from the reference's.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import time
import traceback
from collections.abc import Sequence

import mujoco
import numpy as np

from coorgrasp_drake.contact import Contact
from coorgrasp_drake.controllers.base import Command, Observation
from coorgrasp_drake.controllers.phased import PhasedController
from coorgrasp_drake.controllers.registry import canonical_method, make_controller
from coorgrasp_drake.exceptions import ConfigError, InvalidInput, SolverFailure
from coorgrasp_drake.execution import lift_target, staircase
from coorgrasp_drake.models import AssembledHand, assemble_hand, hand_arm_params
from coorgrasp_drake.models.objects import ObjectModel, load_object
from coorgrasp_drake.models.scene import add_object_to_mjspec, add_table_to_mjspec, perturbed_pose
from coorgrasp_drake.plan_io import PlannedGrasp
from coorgrasp_drake.sims.episode import controller_kinematics
from coorgrasp_drake.sims.episode_result import EpisodeResult
from coorgrasp_drake.sims.metrics import evaluate_episode
from coorgrasp_drake.sims.plans import resolve_plan
from coorgrasp_drake.sims.scenario import EvaluationConfig, GraspScenario
from coorgrasp_drake.tactile_noise import noisy_contacts
from coorgrasp_drake.wrench import normalized_wrench

TIMESTEP = 0.004  # s, the reference's MuJoCo step
SUBSTEPS = 5  # stairs per control period (reference 1.5: 50 Hz at 10 Hz control)
CONDIM = 4
FRICTION = (0.6, 0.02)  # sliding, torsional (m)
HAND_SOLIMP = (0.5, 0.99, 0.0001)  # dmin, dmax, width (m)
HAND_SOLREF = (0.005, 1.0)  # time constant (s), damping ratio
OBJECT_NAME = "object"
LIFT_JOINT = 2  # the arm's z slide in the joint order
# geom kinds in MujocoScene.geom_kind
OTHER, ROBOT, SENSING, OBJECT = 0, 1, 2, 3
_HAND_IS_GEOM2 = np.diag([-1.0, 1.0, -1.0])  # R -> R diag(-1, 1, -1), f -> diag(1, -1, 1) f


@dc.dataclass(eq=False)
class MujocoScene:
    """The compiled episode model, its data, and the index arrays the loop reads.

    Attributes:
        model, data: the MuJoCo model (robot, object, table) and its state.
        hand: the robot it was built from.
        object_body: body id of the object.
        qpos_index: (n,) qpos address of each joint in `hand.joint_names` order.
        ctrl_index: (nu,) ctrl slot of each actuator in `hand.actuator_names` order.
        ctrl_joint: (nu,) `hand.actuator_to_joint`: ctrl[ctrl_index] = q[ctrl_joint].
        object_qpos: (7,) qpos addresses of the object's free joint (x y z qw qx qy qz).
        geom_kind: (ngeom,) OTHER, ROBOT (non-sensing robot geom), SENSING or OBJECT.
        geom_body: (ngeom,) robot body name of each robot geom ('' otherwise).
        geom_name: (ngeom,) geom names (robot geoms as in `hand.geom_names`).
        weight: N, magnitude of the object's weight applied during the episode.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    hand: AssembledHand
    object_body: int
    qpos_index: np.ndarray
    ctrl_index: np.ndarray
    ctrl_joint: np.ndarray
    object_qpos: np.ndarray
    geom_kind: np.ndarray
    geom_body: tuple[str, ...]
    geom_name: tuple[str, ...]
    weight: float

    def joint_positions(self) -> np.ndarray:
        """Measured q, (n,) in `hand.joint_names` order, m or rad."""
        return self.data.qpos[self.qpos_index].copy()

    def set_command(self, q: np.ndarray) -> None:
        """Position targets of every actuator from q, (n,) in joint order."""
        self.data.ctrl[self.ctrl_index] = q[self.ctrl_joint]

    def object_pose(self) -> np.ndarray:
        """X_WO as [x y z qw qx qy qz] (m, unit quaternion with qw >= 0)."""
        pose = self.data.qpos[self.object_qpos].copy()
        pose[3:] /= np.linalg.norm(pose[3:])
        if pose[3] < 0:
            pose[3:] = -pose[3:]
        return pose

    def apply_object_weight(self) -> None:
        """(0, 0, -m g) on the object's COM; it stays in `xfrc_applied` for every step."""
        self.data.xfrc_applied[self.object_body] = [0.0, 0.0, -self.weight, 0.0, 0.0, 0.0]


# -- building -------------------------------------------------------------------------------
def set_reference_options(spec: mujoco.MjSpec, timestep: float = TIMESTEP) -> None:
    """The reference's global options (section 1.1); the hand XML's `<option>` is replaced."""
    spec.option.timestep = timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = 2
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    # One contact per convex pair, as in the reference's MuJoCo 3.3.2, where multi-contact
    # convex collision was opt-in; newer versions enable it by default.
    multiccd = getattr(mujoco.mjtDisableBit, "mjDSBL_MULTICCD", None)
    if multiccd is not None:
        spec.option.disableflags |= int(multiccd)


def set_robot_contact_parameters(spec: mujoco.MjSpec) -> None:
    """condim 4, friction [0.6, 0.02, *], stiff solimp / solref on every geom of `spec`.

    Call it on the robot-only spec, before the object and table are added.
    """
    for geom in spec.geoms:
        geom.condim = CONDIM
        geom.friction = [*FRICTION, geom.friction[2]]
        geom.solimp = [*HAND_SOLIMP, *list(geom.solimp)[3:]]
        geom.solref = list(HAND_SOLREF)


def _robot_geom_names(model: mujoco.MjModel, hand: AssembledHand) -> dict[int, tuple[str, str]]:
    """Geom id in `model` -> (robot body name, geom name as in `hand.geom_names`).

    Matched by body name and the geom's rank within its body, since the table
    (a world geom) shifts the ids relative to `hand.mj_model`.
    """
    robot = hand.mj_model
    out = {}
    for name in hand.body_names:
        b, rb = model.body(name).id, robot.body(name).id
        if model.body_geomnum[b] != robot.body_geomnum[rb]:
            raise InvalidInput(f"body {name!r} has {model.body_geomnum[b]} geoms in the episode "
                               f"model but {robot.body_geomnum[rb]} in hand {hand.name!r}; "
                               "rebuild the hand with assemble_hand")
        for k in range(int(model.body_geomnum[b])):
            out[int(model.body_geomadr[b]) + k] = (
                name, hand.geom_names[int(robot.body_geomadr[rb]) + k])
    return out


def build_mujoco_scene(hand: AssembledHand, object_model: ObjectModel, object_pose,
                       q_start: np.ndarray, *, timestep: float = TIMESTEP,
                       gravity: float = 10.0) -> MujocoScene:
    """The episode's model and state (see the module docstring).

    Args:
        object_pose: X_WO [x y z qw qx qy qz] (m), the free joint's start.
        q_start: (n,) robot start positions and commands, `hand.joint_names` order.
        gravity: m/s^2; the object's weight is gravity * object_model.mass.
    """
    q_start = np.asarray(q_start, dtype=float)
    if q_start.shape != (len(hand.joint_names),) or not np.all(np.isfinite(q_start)):
        raise InvalidInput(f"q_start must be {len(hand.joint_names)} finite joint positions "
                           f"in the joint order of {hand.name!r}, got shape {q_start.shape}")
    spec = hand.mj_spec.copy()
    set_reference_options(spec, timestep)
    set_robot_contact_parameters(spec)
    for name in hand.body_names:
        spec.add_exclude(bodyname1="world", bodyname2=name)
    add_object_to_mjspec(spec, object_model, name=OBJECT_NAME, pose=object_pose)
    add_table_to_mjspec(spec, obj=object_model)
    model = spec.compile()
    data = mujoco.MjData(model)

    object_body = model.body(OBJECT_NAME).id
    robot = _robot_geom_names(model, hand)
    kind = np.full(model.ngeom, OTHER, dtype=np.int8)
    sensing = set(hand.sensing_body_names)
    for g, (body, _) in robot.items():
        kind[g] = SENSING if body in sensing else ROBOT
    kind[model.geom_bodyid == object_body] = OBJECT
    names = tuple(robot[g][1] if g in robot else model.geom(g).name for g in range(model.ngeom))
    joint = model.joint(f"{OBJECT_NAME}_joint")
    scene = MujocoScene(
        model=model, data=data, hand=hand, object_body=object_body,
        qpos_index=np.array([model.joint(j).qposadr[0] for j in hand.joint_names]),
        ctrl_index=np.array([model.actuator(a).id for a in hand.actuator_names]),
        ctrl_joint=hand.actuator_to_joint,
        object_qpos=np.arange(int(joint.qposadr[0]), int(joint.qposadr[0]) + 7),
        geom_kind=kind, geom_body=tuple(robot[g][0] if g in robot else ""
                                        for g in range(model.ngeom)),
        geom_name=names, weight=float(gravity * object_model.mass))
    data.qpos[scene.qpos_index] = q_start
    scene.set_command(q_start)
    mujoco.mj_forward(model, data)
    return scene


# -- tactile sensing --------------------------------------------------------------------------
@functools.lru_cache(maxsize=16)
def _kind_mask(kinds: tuple[int, ...]) -> np.ndarray:
    """Lookup table: geom kind -> is it one of `kinds`."""
    mask = np.zeros(max(OTHER, ROBOT, SENSING, OBJECT) + 1, dtype=bool)
    mask[list(kinds)] = True
    mask.setflags(write=False)
    return mask


def _contact_rows(scene: MujocoScene, first: Sequence[int], second: Sequence[int]
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Indices of the contacts between a geom of a `first` kind and one of a `second`
    kind, and whether the `first` geom is MuJoCo's geom2 there (else geom1)."""
    data = scene.data
    if data.ncon == 0:
        return np.zeros(0, dtype=int), np.zeros(0, dtype=bool)
    kinds = scene.geom_kind[data.contact.geom[:data.ncon]]
    is_first, is_second = _kind_mask(tuple(first)), _kind_mask(tuple(second))
    forward = is_first[kinds[:, 0]] & is_second[kinds[:, 1]]
    backward = is_first[kinds[:, 1]] & is_second[kinds[:, 0]]
    rows = np.flatnonzero(forward | backward)
    return rows, ~forward[rows]


def scene_contacts(scene: MujocoScene) -> tuple[Contact, ...]:
    """Every sensing-body / object contact as a Contact (see the module docstring).

    p_W = MuJoCo's contact position (world, m), R_WC columns [n, d, e] with n
    into the object, f_C the force on the object in C (N).
    """
    model, data = scene.model, scene.data
    rows, hand_second = _contact_rows(scene, (SENSING,), (OBJECT,))
    found = []
    wrench = np.zeros(6)
    geoms = data.contact.geom
    for row, flip in zip(rows.tolist(), hand_second.tolist(), strict=True):
        mujoco.mj_contactForce(model, data, row, wrench)
        R = data.contact.frame[row].reshape(3, 3).T.copy()  # a copy: MuJoCo reuses the buffer
        f = wrench[:3].copy()
        hand_geom, object_geom = (geoms[row, 1], geoms[row, 0]) if flip else geoms[row]
        if flip:
            R, f = R @ _HAND_IS_GEOM2, f * (1.0, -1.0, 1.0)
        key = (scene.geom_body[hand_geom], scene.geom_name[hand_geom],
               scene.geom_name[object_geom], row)
        found.append((key, data.contact.pos[row].copy(), R, f))
    found.sort(key=lambda item: item[0])
    return tuple(Contact(p_W, R_WC, f_C, key[0]) for key, p_W, R_WC, f_C in found)


def initial_state_problem(scene: MujocoScene, evaluation: EvaluationConfig) -> str:
    """Why the start is invalid (reference 1.4.3), or '' if it is fine.

    Invalid: a hand-object or hand-hand contact distance below -max_penetration,
    or a hand-object contact whose 6-D force norm exceeds max_force. 'Hand' is
    every robot body, sensing or not.
    """
    data, robot = scene.data, (ROBOT, SENSING)
    hand_object = _contact_rows(scene, robot, (OBJECT,))[0]
    hand_hand = _contact_rows(scene, robot, robot)[0]
    for label, rows in (("hand-object", hand_object), ("hand-hand", hand_hand)):
        depth = -float(np.min(data.contact.dist[rows])) if len(rows) else 0.0
        if depth > evaluation.max_penetration:
            return (f"{label} penetration {1e3 * depth:.1f} mm > "
                    f"{1e3 * evaluation.max_penetration:.1f} mm at the start")
    wrench = np.zeros(6)
    for row in hand_object.tolist():
        mujoco.mj_contactForce(scene.model, data, row, wrench)
        if np.linalg.norm(wrench) > evaluation.max_force:
            return (f"hand-object force {np.linalg.norm(wrench):.2f} N > "
                    f"{evaluation.max_force} N at the start")
    return ""


# -- execution ------------------------------------------------------------------------------
def steps_per_stair(model: mujoco.MjModel, period: float, substeps: int) -> int:
    """MuJoCo steps each stair is held; the period must split into whole stairs of steps."""
    steps = period / model.opt.timestep
    if abs(steps - round(steps)) > 1e-9 or round(steps) % substeps:
        raise ConfigError("controller.path.control_rate", 1.0 / period,
                          f"the control period must be a multiple of {substeps} MuJoCo steps "
                          f"of {model.opt.timestep} s (e.g. 10 Hz at 4 ms)")
    return int(round(steps)) // substeps


def execute(scene: MujocoScene, q_prev: np.ndarray, q_cur: np.ndarray, period: float,
            substeps: int, stair_steps: int) -> None:
    """One control period: `substeps` stairs from q_prev to q_cur, each held `stair_steps`."""
    for stair in range(substeps):
        scene.set_command(staircase(q_prev, q_cur, stair * period / substeps, period, substeps))
        mujoco.mj_step(scene.model, scene.data, stair_steps)


# -- the episode ----------------------------------------------------------------------------
@dc.dataclass
class _Loop:
    """What the tick loop accumulates besides the series."""

    true_contacts: list = dc.field(default_factory=list)
    solve_ms: list = dc.field(default_factory=list)
    balance_ms: list = dc.field(default_factory=list)
    finished_tick: int | None = None
    final: Command | None = None  # the controller's finishing command
    lift_base: np.ndarray | None = None  # the last command before the lift, (n,)


def _check_plan(grasp: PlannedGrasp, hand: AssembledHand) -> None:
    missing = [j for j in hand.joint_names if j not in grasp.plan.joint_names]
    if missing:
        raise InvalidInput(f"plan {grasp.name!r} has no value for joints {missing[:4]} of hand "
                           f"{hand.name!r}; was it planned for another hand ({grasp.hand!r})?")


def run_mujoco_episode(scenario: GraspScenario, *, grasp: PlannedGrasp | None = None,
                       hand: AssembledHand | None = None, name: str = "") -> EpisodeResult:
    """Build, check, simulate and evaluate one episode in MuJoCo (see the module docstring).

    Same statuses, metrics and series as `run_episode` with engine 'drake'.
    `scenario.station` is not used except its `gravity` (the object's weight).

    Raises:
        InvalidInput, ConfigError: a plan for another hand, or a control period
            that is not a whole number of stairs of MuJoCo steps.
    """
    start = time.perf_counter()
    scenario = scenario.validate()
    grasp = grasp or resolve_plan(scenario)
    hand = hand or assemble_hand(scenario.hand, sensing=scenario.sensing)
    _check_plan(grasp, hand)
    method = canonical_method(scenario.method)
    controller = make_controller(method, hand_arm_params(hand), scenario.controller)
    q_start = controller.reset(grasp.plan)
    object_model = load_object(grasp.object, grasp.object_scale)
    pose = perturbed_pose(grasp.object_pose, scenario.offset, scenario.direction)
    scene = build_mujoco_scene(hand, object_model, pose, q_start,
                               gravity=scenario.station.gravity)
    stair_steps = steps_per_stair(scene.model, controller.config.dt, SUBSTEPS)
    kinematics = controller_kinematics(hand) if method != "open_loop" else None
    result = EpisodeResult(
        name=name or grasp.name, hand=scenario.hand, method=method, engine="mujoco",
        offset=scenario.offset, direction=scenario.direction, noise=scenario.noise,
        seed=scenario.seed, status="error", build_s=time.perf_counter() - start)
    problem = initial_state_problem(scene, scenario.evaluation)
    if problem:
        result.status, result.message = "invalid_initialization", problem
        result.wall_s = time.perf_counter() - start
        return result
    try:
        loop = _simulate(scenario, scene, controller, kinematics, stair_steps, result)
        evaluate_episode(result, loop.true_contacts, scenario.lift.height,
                         scenario.evaluation.success_tolerance,
                         int(round(scenario.evaluation.wrench_window / controller.config.dt)))
    except SolverFailure as error:
        result.status, result.message = "solver_degraded", str(error)
    except Exception as error:  # noqa: BLE001 - the batch must keep going; the status says so
        result.status = "error"
        result.message = f"{type(error).__name__}: {error}\n{traceback.format_exc(limit=4)}"
    result.wall_s = time.perf_counter() - start
    return result


def _simulate(scenario: GraspScenario, scene: MujocoScene, controller: PhasedController,
              kinematics, stair_steps: int, result: EpisodeResult) -> _Loop:
    """The tick loop: sense, control (or lift), record, execute; fills `result`'s series."""
    period = controller.config.dt
    path = controller.path
    lift_ticks = max(int(round((scenario.lift.duration + scenario.lift.hold) / period)), 1)
    max_ticks = 3 * len(path) + lift_ticks + 5  # every method stops by 2 L; this is a guard
    loop = _Loop()
    scene.apply_object_weight()
    q_cur = path.start.copy()
    for k in range(max_ticks):
        true = scene_contacts(scene)
        measured = noisy_contacts(true, scenario.noise, scenario.seed, k)
        if loop.finished_tick is None:
            command = controller.step(Observation(scene.joint_positions(), q_cur, measured, k,
                                                  kinematics))
            _account(loop, command, result)
            loop.true_contacts.append(true)
            if command.finished:
                loop.finished_tick, loop.final, loop.lift_base = k, command, q_cur.copy()
        if loop.finished_tick is None:
            q_next = command.q_d
        else:
            command = loop.final
            q_next = lift_target(loop.lift_base, LIFT_JOINT, (k - loop.finished_tick) * period,
                                 period, scenario.lift)
        _record(result, k * period, command, measured, true, q_next, path.target(k),
                scene.object_pose())
        if loop.finished_tick is not None and k - loop.finished_tick >= lift_ticks:
            break
        execute(scene, q_cur, q_next, period, SUBSTEPS, stair_steps)
        q_cur = q_next
    result.sim_s = float(scene.data.time)
    result.ticks = loop.finished_tick if loop.finished_tick is not None else len(result.series.t)
    result.solver_ms_mean = float(np.mean(loop.solve_ms)) if loop.solve_ms else float("nan")
    result.solver_ms_median = float(np.median(loop.solve_ms)) if loop.solve_ms else float("nan")
    result.balance_ms_mean = float(np.mean(loop.balance_ms)) if loop.balance_ms else float("nan")
    return loop


def _account(loop: _Loop, command: Command, result: EpisodeResult) -> None:
    """Solver timing and degraded ticks of one controller step."""
    if command.degraded:
        result.degraded_ticks += 1
    if command.solve_time > 0:
        loop.solve_ms.append(1e3 * command.solve_time)
    if np.isfinite(command.balance):
        loop.balance_ms.append(1e3 * command.balance_time)


def _record(result: EpisodeResult, t: float, command: Command, measured: Sequence[Contact],
            true: Sequence[Contact], q_next: np.ndarray, q_path: np.ndarray,
            object_pose: np.ndarray) -> None:
    """One series row, as sims/episode.py records it (status '' once finished)."""
    bodies: dict[str, float] = {}
    for c in measured:
        bodies[c.body] = bodies.get(c.body, 0.0) + float(c.f_C[0])
    stepped = not command.finished
    result.series.append(
        t=t, phase=int(command.phase), balance=command.balance,
        desired_force=command.desired_force,
        normal_force_sum=float(sum(c.f_C[0] for c in measured)), body_normal_forces=bodies,
        normalized_wrench=float(np.linalg.norm(normalized_wrench(true))) if true else 0.0,
        palm_adjustment=(q_next[:6] - q_path[:6]).tolist(), object_pose=object_pose.tolist(),
        status=command.status.value if stepped else "",
        solve_ms=1e3 * command.solve_time if stepped else 0.0)
