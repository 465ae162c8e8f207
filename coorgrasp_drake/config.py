"""Typed controller configuration, loadable from YAML, with the paper's values as defaults.

Weights are per control tick, as the reference applies them at 10 Hz (its
velocity term 0.01*|u/dt|^2 at dt = 0.1 s is weight 1.0 on |u|^2 here); the
step bounds and force increments scale with the control rate, so a faster
controller follows the same path in the same time.

Where the paper and the authors' code differ, the default follows the code's
current revision when the code's choice keeps the programs feasible or
reproduces the published numbers, and the other choice is a field here:
see `docs/design-decisions.md`.

Load with `load_controller_config(filename=..., data=..., child_name=...)`;
unknown keys are rejected with the offending name (pydrake's yaml_load_typed).
"""

import copy
import dataclasses as dc
from importlib import resources

import yaml
from pydrake.common.yaml import yaml_load_typed

from coorgrasp_drake.conic_qp import FRICTION_CONES
from coorgrasp_drake.drake_program import SOLVERS
from coorgrasp_drake.exceptions import ConfigError
from coorgrasp_drake.kinematics import QD_JACOBIAN_FORMS

FAILURE_POLICIES = ("apply_candidate", "hold", "fail_episode")
FORCE_SCHEDULES = ("reference", "paper")
TANGENTIAL_MODELS = ("soft", "hard")


@dc.dataclass
class PathConfig:
    """Guiding path pre-grasp -> grasp -> squeeze (paper Sec. V)."""

    control_rate: float = 10.0  # Hz
    approach_duration: float = 2.0  # s, pre-grasp -> grasp
    grasp_duration: float = 2.0  # s, grasp -> squeeze
    pregrasp_extrapolation: float = 3.0  # hand pre-grasp = grasp + 3 (pre - grasp)
    arm_pregrasp_is_grasp: bool = True  # the arm starts at its grasp pose
    clip_pregrasp_to_limits: bool = False  # the reference does not clip


@dc.dataclass
class PhaseConfig:
    """Phase transition and desired total normal force (paper Sec. IV-B.3, eq. 18)."""

    balance_threshold: float = 0.2  # eps_b on || w_bar ||
    balance_mu: float = 0.3  # friction coefficient of the criterion's cones
    balance_normalized: bool = True  # False: threshold || G f* || instead
    full_path_fallback: bool = True  # grasp once the path is complete
    allow_return_to_approach: bool = True  # re-evaluate the criterion every tick
    force_schedule: str = "reference"  # 'reference' or 'paper' (eq. 18)
    approach_force: float = 0.2  # F_appr, N
    # The approach bound while the measured contacts cannot balance (metric >= eps_b), N;
    # None: F_appr throughout (the paper). See docs/design-decisions.md ("Robust approach").
    unbalanced_force: float | None = None
    final_force_margin: float = 0.2  # reference caps F_des at F_ub + margin, N
    max_duration_factor: float = 2.0  # hard limit = factor x path length
    # The criterion's solver ('' = solver.name). With two nearly collinear contacts the
    # minimizer of ||G f|| is not unique and the normalized metric depends on which one the
    # solver returns: 'slsqp' (from f = 0) returns the authors' (docs/design-decisions.md).
    balance_solver: str = ""


@dc.dataclass
class ApproachConfig:
    """Approach MPC weights (paper eqs. 9-12)."""

    guide_weight: float = 1.0  # W_g on hand joints (arm 0)
    palm_weights: list[float] = dc.field(
        default_factory=lambda: [0.0, 0.0, 100.0, 10.0, 10.0, 10.0]
    )  # W_p on [x, y, z, rx, ry, rz] of the palm error in world
    tangential_motion_weight: float = 1e3  # W_t on (d, e) contact motion
    # W_n on the normal contact motion while the contacts cannot balance (metric >= eps_b)
    # and the arm moves: the object is not held, so a push moves it; 0 = the paper; the
    # 'robust' preset: 1e3. See docs/design-decisions.md ("Robust approach").
    unbalanced_normal_motion_weight: float = 0.0
    velocity_weight: float = 1.0
    acceleration_weight: float = 10.0
    tangential_model: bool = True  # full 3-D motion-contact equality (False: normal only)
    arm_motion: bool = True  # False freezes the arm while approaching ('no_arm')


@dc.dataclass
class GraspConfig:
    """Grasp MPC weights (paper eqs. 13-19, plus the reference's extra terms)."""

    guide_weight: float = 1.0  # W_g on hand joints of fingers not in contact
    wrench_weight: float = 1.0  # || G f ||^2
    tangential_mismatch_weight: float = 0.1  # soft tangential model
    joint_load_weight: float = 0.01  # || J_n,h^T f_n ||^2
    tangential_motion_weight: float = 0.0
    velocity_weight: float = 1.0
    acceleration_weight: float = 10.0
    contact_joint_velocity_factor: float = 100.0  # on joints of touching chains
    friction_mu: float = 0.3  # mu_hat, below the true 0.6 on purpose
    tangential_model: str = "soft"  # 'soft' (reference) or 'hard' (paper)
    hand_only_model: bool = True  # K_s from hand joints only (arm frozen)
    increase_force: bool = False  # forbid predicted normal-force decrease


@dc.dataclass
class ContactModelConfig:
    """Motion-contact model K_s (paper eq. 7)."""

    object_stiffness: float = 1e5  # K_o, N/m per axis
    kp_clip: float = 1000.0  # joint stiffness clipped to this in the model
    coupled: bool = True  # couple contacts through shared joints
    condition_limit: float = 1e12
    # J(q_d) of the model: 'corrected' (the authors' current code) or 'reference' (their older
    # revision, which made the published results: the frame change in contact coordinates)
    qd_jacobian: str = "corrected"


@dc.dataclass
class SolverConfig:
    """How the programs are solved and what a failed solve does."""

    name: str = "auto"  # auto (fastest exact), clarabel, osqp, scs, slsqp (the paper's)
    friction_cone: str = "soc"  # exact second-order cone, or 'pyramid' (pure QP)
    pyramid_faces: int = 4
    failure_policy: str = "apply_candidate"  # apply_candidate, hold, fail_episode
    force_sum_slack_weight: float = 1e4  # exact L1 penalty on the force-sum row; 0: hard
    log_file: str = ""


@dc.dataclass
class BaselineConfig:
    """Feedback control and independent forces (reference Sec. 4)."""

    feedback_duration_factor: float = 1.2  # bs1 runs 1.2 x path length
    alpha_max: float = 0.8
    independent_force_weight: float = 1.0
    independent_duration_factor: float = 1.2


@dc.dataclass
class ControllerConfig:
    """Everything a controller needs besides the robot's own numbers."""

    path: PathConfig = dc.field(default_factory=PathConfig)
    phase: PhaseConfig = dc.field(default_factory=PhaseConfig)
    approach: ApproachConfig = dc.field(default_factory=ApproachConfig)
    grasp: GraspConfig = dc.field(default_factory=GraspConfig)
    contact_model: ContactModelConfig = dc.field(default_factory=ContactModelConfig)
    solver: SolverConfig = dc.field(default_factory=SolverConfig)
    baselines: BaselineConfig = dc.field(default_factory=BaselineConfig)

    def validate(self) -> "ControllerConfig":
        """Raise ConfigError naming the first bad field; return self."""
        _positive(self, "path.control_rate", "path.approach_duration", "path.grasp_duration",
                  "phase.balance_mu", "grasp.friction_mu", "contact_model.object_stiffness",
                  "contact_model.kp_clip", "phase.max_duration_factor",
                  "baselines.feedback_duration_factor", "baselines.independent_duration_factor")
        _non_negative(self, "path.pregrasp_extrapolation", "phase.balance_threshold",
                      "phase.approach_force", "phase.final_force_margin",
                      "approach.guide_weight", "approach.tangential_motion_weight",
                      "approach.unbalanced_normal_motion_weight",
                      "approach.velocity_weight", "approach.acceleration_weight",
                      "grasp.guide_weight", "grasp.wrench_weight",
                      "grasp.tangential_mismatch_weight", "grasp.joint_load_weight",
                      "grasp.tangential_motion_weight", "grasp.velocity_weight",
                      "grasp.acceleration_weight", "grasp.contact_joint_velocity_factor",
                      "solver.force_sum_slack_weight", "baselines.alpha_max",
                      "baselines.independent_force_weight")
        _choice(self, "phase.force_schedule", FORCE_SCHEDULES)
        if self.phase.unbalanced_force is not None:
            _non_negative(self, "phase.unbalanced_force")
        _choice(self, "grasp.tangential_model", TANGENTIAL_MODELS)
        _choice(self, "solver.failure_policy", FAILURE_POLICIES)
        _choice(self, "contact_model.qd_jacobian", QD_JACOBIAN_FORMS)
        _choice(self, "solver.friction_cone", FRICTION_CONES)
        _choice(self, "solver.name", SOLVERS)
        _choice(self, "phase.balance_solver", ("", *SOLVERS))
        if len(self.approach.palm_weights) != 6 or min(self.approach.palm_weights) < 0:
            raise ConfigError("approach.palm_weights", self.approach.palm_weights,
                              "give 6 non-negative weights for [x, y, z, rx, ry, rz]")
        if self.solver.pyramid_faces < 3:
            raise ConfigError("solver.pyramid_faces", self.solver.pyramid_faces,
                              "a pyramid needs at least 3 faces")
        return self

    @property
    def dt(self) -> float:
        return 1.0 / self.path.control_rate


def _get(config, dotted: str):
    value = config
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def _positive(config, *fields):
    for name in fields:
        value = _get(config, name)
        if not (isinstance(value, (int, float)) and value > 0):
            raise ConfigError(name, value, "must be a number > 0")


def _non_negative(config, *fields):
    for name in fields:
        value = _get(config, name)
        if not (isinstance(value, (int, float)) and value >= 0):
            raise ConfigError(name, value, "must be a number >= 0")


def _choice(config, name, valid):
    value = _get(config, name)
    if value not in valid:
        raise ConfigError(name, value, f"choose one of {', '.join(valid)}")


def check_yaml_keys(schema, mapping, prefix: str = "") -> None:
    """Raise ConfigError naming the dotted path of the first key `schema` does not have."""
    if not isinstance(mapping, dict):
        return
    fields = _schema_fields(schema)
    for key, value in mapping.items():
        path = f"{prefix}{key}"
        if key not in fields:
            raise ConfigError(path, value, f"unknown key; valid keys here: {', '.join(fields)}")
        if _schema_fields(fields[key]):
            check_yaml_keys(fields[key], value, path + ".")


def _schema_fields(schema) -> dict:
    """Field name -> type of a dataclass or of a pydrake config struct (its __fields__)."""
    if dc.is_dataclass(schema):
        return {f.name: f.type for f in dc.fields(schema)}
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def read_yaml_mapping(*, filename=None, data=None) -> dict:
    """The YAML mapping of a file or a string; ConfigError with the line if it is not one."""
    if data is None:
        with open(filename) as stream:
            data = stream.read()
    text = data
    try:
        document = yaml.safe_load(text) or {}
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(error, "problem", None) or type(error).__name__
        raise ConfigError(filename or "yaml data", text if len(text) < 80 else text[:77] + "...",
                          f"not valid YAML: {problem}{where}") from None
    if not isinstance(document, dict):
        raise ConfigError(filename or "yaml data", text, "give a YAML mapping, e.g. "
                          "'{station: {plant: {time_step: 0.002}}}'")
    return document


def load_typed_yaml(schema, *, filename=None, data=None, child_name=None, defaults=None):
    """A dataclass from YAML via pydrake, with errors that name the bad key."""
    document = read_yaml_mapping(filename=filename, data=data)
    if child_name is not None:
        if child_name not in document:
            raise ConfigError(child_name, None,
                              f"no such entry; choose one of {', '.join(document)}")
        document = document[child_name] or {}
    check_yaml_keys(schema, document)
    try:
        base = copy.deepcopy(defaults) if defaults is not None else schema()
        return yaml_load_typed(schema=schema, data=yaml.safe_dump(document), defaults=base)
    except (RuntimeError, ValueError, TypeError) as error:
        raise ConfigError(filename or "yaml data", child_name, str(error)) from error


def load_controller_config(
    *, filename: str | None = None, data: str | None = None, child_name: str | None = None,
    defaults: ControllerConfig | None = None,
) -> ControllerConfig:
    """ControllerConfig from a YAML file or string, over `defaults` (the paper's values).

    With neither `filename` nor `data`, loads the named preset `child_name`
    (default 'reference') from the presets shipped with the package.
    """
    if filename is None and data is None:
        data = resources.files("coorgrasp_drake").joinpath("controller_presets.yaml").read_text()
        child_name = child_name or "reference"
    config = load_typed_yaml(ControllerConfig, filename=filename, data=data,
                             child_name=child_name, defaults=defaults)
    return config.validate()
