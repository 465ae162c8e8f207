"""run_episode: one planned grasp, executed end to end in the Drake station.

The episode diagram wires the station (plant, SceneGraph, optional Meshcat),
the TactileEstimator (contact results -> contacts, with optional noise), the
controller sub-diagram of the chosen method (MakeGraspController) and two
joint-order adapters (plant state -> measured joints in the controller's
order; desired joints -> the robot's desired-state port in actuator order).
The controller's kinematics come from a robot-only MultibodyPlant parsed from
the same model, with its own context.

The simulation advances one control tick at a time so every tick is recorded
(phase, forces, balance, object pose, solve status); it ends when the lift is
over. Runtime failures become an `error` status with the message, never an
exception, so a batch run keeps its finished episodes.
"""

from __future__ import annotations

import dataclasses as dc
import time
import traceback

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import MatrixGain

from coorgrasp_drake.controllers.phased import PhasedController, Supervision
from coorgrasp_drake.controllers.registry import canonical_method, make_controller
from coorgrasp_drake.exceptions import InvalidInput, SolverFailure
from coorgrasp_drake.kinematics import PlantKinematics
from coorgrasp_drake.models import AssembledHand, add_hand_to_plant, assemble_hand, hand_arm_params
from coorgrasp_drake.models.objects import load_object
from coorgrasp_drake.plan_io import PlannedGrasp
from coorgrasp_drake.sims.episode_result import EpisodeResult
from coorgrasp_drake.sims.metrics import evaluate_episode
from coorgrasp_drake.sims.plans import resolve_plan
from coorgrasp_drake.sims.scenario import GraspScenario
from coorgrasp_drake.sims.station import GraspStation, MakeGraspStation, object_start_pose
from coorgrasp_drake.systems import MakeGraspController, SetGraspPlan, TactileEstimator
from coorgrasp_drake.systems.control_clock import ControlClock
from coorgrasp_drake.wrench import normalized_wrench

STAGE_SPACING = 2e-4  # s; 4 x spacing < the plant's time step (see systems/control_clock.py)


@dc.dataclass
class Episode:
    """A built episode: the root diagram and the handles to drive and read it."""

    scenario: GraspScenario
    grasp: PlannedGrasp
    station: GraspStation
    controller: PhasedController
    controller_diagram: object
    estimator: TactileEstimator
    diagram: object
    context: object
    clock: ControlClock
    X_WO_start: RigidTransform


_KINEMATICS: dict[int, tuple[AssembledHand, PlantKinematics]] = {}


def controller_kinematics(hand: AssembledHand) -> PlantKinematics:
    """Contact and palm Jacobians from a robot-only plant of the same model.

    One per hand and process: the plant is only read (through its own
    context), and building it per episode cost time and memory that pydrake
    does not give back.
    """
    cached = _KINEMATICS.get(id(hand))
    if cached is not None and cached[0] is hand:
        return cached[1]
    plant = MultibodyPlant(0.0)
    add_hand_to_plant(plant, hand, weightless=True, mujoco_collision_filter=False)
    plant.Finalize()
    kinematics = PlantKinematics(plant, hand.joint_names, hand.palm_body_name)
    if len(_KINEMATICS) >= 8:
        _KINEMATICS.clear()
    _KINEMATICS[id(hand)] = (hand, kinematics)
    return kinematics


def build_episode(scenario: GraspScenario, grasp: PlannedGrasp | None = None,
                  meshcat: Meshcat | None = None, hand: AssembledHand | None = None
                  ) -> Episode:
    """Everything of one episode, ready to simulate (state set to the prepared pre-grasp)."""
    scenario = scenario.validate()
    grasp = grasp or resolve_plan(scenario)
    hand = hand or assemble_hand(scenario.hand, sensing=scenario.sensing)
    missing = [j for j in hand.joint_names if j not in grasp.plan.joint_names]
    if missing:
        raise InvalidInput(f"plan {grasp.name!r} has no value for joints {missing[:4]} of hand "
                           f"{hand.name!r}; was it planned for another hand ({grasp.hand!r})?")
    robot = hand_arm_params(hand)
    controller = make_controller(canonical_method(scenario.method), robot, scenario.controller)
    clock = ControlClock(controller.config.dt, STAGE_SPACING)
    if scenario.station.time_step <= 4 * STAGE_SPACING:
        raise InvalidInput(f"station.time_step {scenario.station.time_step} s is too short for "
                           f"the controller's stage spacing; use >= {5 * STAGE_SPACING} s")
    object_model = load_object(grasp.object, grasp.object_scale)

    X_WO = object_start_pose(grasp, object_model, scenario)
    builder = DiagramBuilder()
    station = MakeGraspStation(scenario, meshcat, hand=hand, object_model=object_model,
                               X_WO=X_WO, builder=builder)
    plant = station.plant
    kinematics = controller_kinematics(hand) if scenario.method != "open_loop" else None
    controller_diagram = builder.AddNamedSystem(
        "controller", MakeGraspController(controller, kinematics, lift=scenario.lift,
                                          lift_joint=2, stage_spacing=STAGE_SPACING))
    sensing = [plant.GetBodyByName(name, station.robot) for name in hand.sensing_body_names]
    estimator = builder.AddNamedSystem("tactile_estimator", TactileEstimator(
        plant, station.scene_graph, station.object_body, sensing, clock,
        noise_scale=scenario.noise, seed=scenario.seed))
    n = robot.num_joints
    measured = builder.AddNamedSystem(
        "measured_position", MatrixGain(np.hstack([np.eye(n), np.zeros((n, n))])))
    to_actuators = np.zeros((2 * len(hand.actuator_names), n))
    to_actuators[np.arange(len(hand.actuator_names)), hand.actuator_to_joint] = 1.0
    desired = builder.AddNamedSystem("desired_state", MatrixGain(to_actuators))
    builder.Connect(plant.get_state_output_port(station.robot), measured.get_input_port())
    builder.Connect(measured.get_output_port(),
                    controller_diagram.GetInputPort("measured_position"))
    builder.Connect(plant.get_contact_results_output_port(), estimator.contact_results_port)
    builder.Connect(estimator.contacts_port, controller_diagram.GetInputPort("contacts"))
    builder.Connect(controller_diagram.GetOutputPort("desired_position"),
                    desired.get_input_port())
    builder.Connect(desired.get_output_port(),
                    plant.get_desired_state_input_port(station.robot))
    diagram = builder.Build()
    diagram.set_name("grasp_episode")
    context = diagram.CreateDefaultContext()
    path = SetGraspPlan(controller_diagram, context, grasp.plan)
    station.set_robot_positions(context, path.start)
    station.set_object_pose(context, X_WO)
    return Episode(scenario, grasp, station, controller, controller_diagram, estimator,
                   diagram, context, clock, X_WO)


def initial_state_problem(episode: Episode) -> str:
    """Why the start is invalid (reference 1.4.3), or '' if it is fine."""
    station, context = episode.station, episode.context
    evaluation = episode.scenario.evaluation
    plant = station.plant
    plant_context = plant.GetMyContextFromRoot(context)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    robot_bodies = set(plant.GetBodyIndices(station.robot))

    def owner(geometry):
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(geometry))
        if body.index() == station.object_body.index():
            return "object"
        return "robot" if body.index() in robot_bodies else "world"

    for pair in query.ComputePointPairPenetration():
        owners = {owner(pair.id_A), owner(pair.id_B)}
        if "robot" in owners and owners <= {"robot", "object"} \
                and pair.depth > evaluation.max_penetration:
            kind = "hand-hand" if owners == {"robot"} else "hand-object"
            return (f"{kind} penetration {1e3 * pair.depth:.1f} mm > "
                    f"{1e3 * evaluation.max_penetration:.1f} mm at the start")
    contacts = episode.estimator.contacts_port.Eval(
        episode.estimator.GetMyContextFromRoot(context))
    forces = [np.linalg.norm(c.f_C) for c in contacts]
    if forces and max(forces) > evaluation.max_force:
        return f"hand-object force {max(forces):.2f} N > {evaluation.max_force} N at the start"
    return ""


def run_episode(scenario: GraspScenario, *, grasp: PlannedGrasp | None = None,
                meshcat: Meshcat | None = None, hand: AssembledHand | None = None,
                name: str = "") -> EpisodeResult:
    """Build, check, simulate and evaluate one episode (see the module docstring).

    `scenario.engine == "mujoco"` runs it in the MuJoCo harness instead
    (`coorgrasp_drake.sims.mujoco_harness.run_mujoco_episode`; no Meshcat there).
    """
    if scenario.engine == "mujoco":
        from coorgrasp_drake.sims.mujoco_harness import run_mujoco_episode  # imports this module

        if meshcat is not None:
            raise InvalidInput("Meshcat replays need engine 'drake'; pass meshcat=None with "
                               "engine 'mujoco'")
        return run_mujoco_episode(scenario, grasp=grasp, hand=hand, name=name)
    start = time.perf_counter()
    episode = build_episode(scenario, grasp, meshcat, hand)
    build_s = time.perf_counter() - start
    result = EpisodeResult(
        name=name or episode.grasp.name, hand=scenario.hand,
        method=canonical_method(scenario.method), engine="drake", offset=scenario.offset,
        direction=scenario.direction, noise=scenario.noise, seed=scenario.seed,
        status="error", build_s=build_s)
    problem = initial_state_problem(episode)
    if problem:
        result.status, result.message = "invalid_initialization", problem
        result.wall_s = time.perf_counter() - start
        return result
    if meshcat is not None:
        meshcat.StartRecording(frames_per_second=32.0)
    try:
        _simulate(episode, result)
    except SolverFailure as error:
        result.status, result.message = "solver_degraded", str(error)
    except Exception as error:  # noqa: BLE001 - the batch must keep going; the status says so
        result.status = "error"
        result.message = f"{type(error).__name__}: {error}\n{traceback.format_exc(limit=4)}"
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    result.wall_s = time.perf_counter() - start
    return result


def _simulate(episode: Episode, result: EpisodeResult) -> None:
    scenario, clock = episode.scenario, episode.clock
    diagram, context, station = episode.diagram, episode.context, episode.station
    ctrl = episode.controller_diagram
    ctrl_context = ctrl.GetMyContextFromRoot(context)
    estimator_context = episode.estimator.GetMyContextFromRoot(context)
    path = ctrl.GetSubsystemByName("guiding_path").path(
        ctrl.GetSubsystemByName("guiding_path").GetMyContextFromRoot(context))
    statuses = {name: ctrl.GetOutputPort(name) for name in
                ("approach_status", "grasp_status", "command_status") if ctrl.HasOutputPort(name)}
    lift_ticks = int(round((scenario.lift.duration + scenario.lift.hold) / clock.period))
    max_ticks = 3 * len(path) + lift_ticks + 5  # every method stops by 2 L; this is a guard
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    series = result.series
    solve_ms, balance_ms, finished_tick, previous = [], [], None, {}
    true_contacts = []
    for k in range(max_ticks):
        simulator.AdvanceTo(k * clock.period + 5 * clock.spacing)
        supervision: Supervision = ctrl.GetOutputPort("supervision").Eval(ctrl_context)
        contacts = episode.estimator.true_contacts_port.Eval(estimator_context)
        measured = episode.estimator.contacts_port.Eval(estimator_context)
        command = None
        if not supervision.finished:
            for port in statuses.values():
                value = port.Eval(ctrl_context)
                if value is not None and value is not previous.get(port):
                    command, previous[port] = value, value
        if command is not None and command.degraded:
            result.degraded_ticks += 1
        if command is not None and command.solve_time > 0:
            solve_ms.append(1e3 * command.solve_time)
        fresh = finished_tick is None  # the supervisor decided this tick (not a lift tick)
        if fresh and np.isfinite(supervision.balance):
            balance_ms.append(1e3 * supervision.balance_time)
        if supervision.finished and finished_tick is None:
            finished_tick = k
        if finished_tick is None or k == finished_tick:
            true_contacts.append(contacts)
        X_WO = station.object_pose(context)
        last = ctrl.GetOutputPort("last_command").Eval(ctrl_context)
        bodies: dict[str, float] = {}
        for c in measured:
            bodies[c.body] = bodies.get(c.body, 0.0) + float(c.f_C[0])
        series.append(
            t=k * clock.period, phase=int(supervision.phase), balance=supervision.balance,
            desired_force=supervision.desired_force,
            normal_force_sum=float(sum(c.f_C[0] for c in measured)), body_normal_forces=bodies,
            normalized_wrench=float(np.linalg.norm(normalized_wrench(contacts))) if contacts
            else 0.0,
            palm_adjustment=(last[:6] - path.target(k)[:6]).tolist(),
            object_pose=np.r_[X_WO.translation(), X_WO.rotation().ToQuaternion().wxyz()].tolist(),
            status=command.status.value if command is not None else "",
            solve_ms=1e3 * command.solve_time if command is not None else 0.0)
        if ctrl.GetOutputPort("done").Eval(ctrl_context)[0] > 0.5:
            break
    result.sim_s = float(context.get_time())
    result.ticks = finished_tick if finished_tick is not None else len(series.t)
    result.solver_ms_mean = float(np.mean(solve_ms)) if solve_ms else float("nan")
    result.solver_ms_median = float(np.median(solve_ms)) if solve_ms else float("nan")
    result.balance_ms_mean = float(np.mean(balance_ms)) if balance_ms else float("nan")
    _evaluate(episode, result, true_contacts)


def _evaluate(episode: Episode, result: EpisodeResult, true_contacts) -> None:
    scenario = episode.scenario
    evaluate_episode(result, true_contacts, scenario.lift.height,
                     scenario.evaluation.success_tolerance,
                     int(round(scenario.evaluation.wrench_window / episode.clock.period)))
