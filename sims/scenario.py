"""Typed scenario of one grasp episode, loadable from YAML (pydrake yaml_load_typed).

A scenario names the engine, the hand, the plan, the method, the perturbation
and noise, and carries every setting of the episode:

    scene       the world both engines simulate: gravity and mass of the object,
                friction per contact pair
    execution   command stairs per control period, the lift (joint by name)
    station     the Drake station: Drake's own MultibodyPlantConfig, robot and
                object contact geometry, the stage spacing of a control tick
    mujoco      the MuJoCo engine's options (the reference's, section 1.1)
    controller  the controller (coorgrasp_drake.config)
    evaluation  the start filter and the success test

Named scenarios live in `sims/grasp.scenarios.yaml`; load one with
`load_scenario(child_name="Defaults")` and override fields with `data=`.
Named Drake stations live in `sims/station_presets.yaml`: `station: {preset:
NAME}` in a scenario's YAML sets the fields that preset names (fields given
beside it still win), `station_preset(NAME)` gives its StationConfig.
`SceneSettings.resolve` (sims/settings.py) turns a scenario and a hand into the
numbers the engines use.

This module does not use `from __future__ import annotations`: pydrake's
yaml_load_typed reads the real type annotations.
"""

import dataclasses as dc
import math
from importlib import resources

import yaml
from pydrake.common.yaml import yaml_dump_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from coorgrasp_drake.config import ControllerConfig, load_typed_yaml
from coorgrasp_drake.exceptions import ConfigError
from coorgrasp_drake.execution import ExecutionConfig
from coorgrasp_drake.models.scene import ObjectContact
from coorgrasp_drake.sims.engines.registry import ENGINES
from coorgrasp_drake.sims.units import MAX_OFFSET
from coorgrasp_drake.systems.control_clock import DEFAULT_STAGE_SPACING

# Drake's contact models (MultibodyPlantConfig.contact_model) the station supports: a
# compliant hydroelastic object (hand and table rigid), or point contact everywhere.
CONTACT_MODELS = ("hydroelastic_with_fallback", "hydroelastic", "point")
APPROXIMATIONS = ("lagged", "sap", "similar", "tamsi")
# How the Drake robot's joint targets move between control ticks (see StationConfig).
COMMAND_INTERPOLATIONS = ("ramp", "lift_ramp", "stairs")


@dc.dataclass
class FrictionConfig:
    """Coulomb friction of each contact pair, the same in both engines (reference 1.1).

    The engines combine per-geometry coefficients in their own ways (Drake
    2 a b / (a + b), MuJoCo max); `sims/settings.py` chooses the per-geometry
    values that give these pair values in each.
    """

    hand_object: float = 0.6
    object_table: float = 0.6
    torsional: float = 0.02  # m, MuJoCo's condim-4 torsional coefficient
    rolling: float = 1e-4  # m, MuJoCo's third coefficient (unused at condim 4)


@dc.dataclass
class SceneConfig:
    """The world of the episode, for every engine: the paper's weightless robot and a
    0.1 kg object under gravity (g = 10, as the reference)."""

    gravity: float = 10.0  # m/s^2, on the object only
    object_mass: float = 0.1  # kg
    friction: FrictionConfig = dc.field(default_factory=FrictionConfig)

    def validate(self) -> "SceneConfig":
        for field, value in (("gravity", self.gravity), ("object_mass", self.object_mass)):
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"scene.{field}", value, "must be finite and > 0")
        f = self.friction
        for field in ("hand_object", "object_table", "torsional", "rolling"):
            value = getattr(f, field)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"scene.friction.{field}", value, "must be finite and >= 0")
        if f.hand_object >= 2 * f.object_table:
            raise ConfigError("scene.friction.hand_object", f.hand_object,
                              "Drake's combination 2ab/(a+b) cannot exceed twice the "
                              f"object's coefficient; keep it below {2 * f.object_table}")
        return self


def _default_plant() -> MultibodyPlantConfig:
    # 5 ms with ramped commands (StationConfig): 1.4-1.5x faster than the reference's 4 ms
    # stairs with the same dgn_subset outcomes. 10 ms was 2.3x faster on the dgn_subset but
    # its free-body rotation diverged (omega dt ~ 1) on a quarter of the planned random_urdfs
    # episodes at 2 cm (issue 12). SAP: under 'lagged' a grasped box slipped out of the
    # Shadow hand during the lift (dgn_subset shadow grasp 1). See docs/design-decisions.md.
    return MultibodyPlantConfig(time_step=0.005, contact_model="hydroelastic_with_fallback",
                                discrete_contact_approximation="sap")


@dc.dataclass
class StationConfig:
    """The Drake station (MakeGraspStation): plant, contact geometry, control-tick stages, and
    how the robot's joint targets move between control ticks.

    `command_interpolation`: 'stairs' executes each command in `execution.substeps` equal
    stairs per control period, as the MuJoCo engine and the authors' MuJoCo do (5 stairs of
    20 ms); 'ramp' in one stair per plant step, so that the plant, which samples its desired
    state once per step, sees the joint targets move linearly from one command to the next
    (the period must then be a whole number of plant steps); 'lift_ramp' ramps the lift's
    commands only and keeps the stairs before.

    `preset` names the entry of `sims/station_presets.yaml` these settings started from; it
    takes effect when a scenario is loaded from YAML (`load_scenario`), or through
    `station_preset(name)`.
    """

    plant: MultibodyPlantConfig = dc.field(default_factory=_default_plant)
    # Robot geometry as rigid hydroelastic, so hand-object contacts are hydroelastic surfaces
    # (False: they fall back to point contact against the compliant object).
    robot_hydroelastic: bool = True
    robot_resolution_hint: float = 0.004  # m, mesh size of the robot's curved primitives
    # m the object starts pressed into the table. Resting exactly on it, the object has no
    # contact surface in the first step and falls g dt^2 (1 mm at 10 ms) into the stiff
    # table, which threw 22-26 % of the planned random_urdfs objects before any touch at
    # 10 ms (2 % at 5 ms); 0.02 mm: 0-0.4 % (issue 12, docs/design-decisions.md).
    object_start_depth: float = 2.0e-5
    object_contact: ObjectContact = dc.field(default_factory=ObjectContact)
    # rad per plant step: the object's angular speed is capped at this / time_step (60 rad/s
    # at 5 ms), where Drake's explicit gyroscopic update stays stable (systems/spin_limit.py);
    # a grasped or resting object turns at a few rad/s. 0: no cap.
    object_spin_limit: float = 0.3
    stage_spacing: float = DEFAULT_STAGE_SPACING  # s between the stages of a control tick
    command_interpolation: str = "ramp"  # one of COMMAND_INTERPOLATIONS
    preset: str = "default"  # an entry of sims/station_presets.yaml

    @property
    def hydroelastic(self) -> bool:
        """Whether the object (and with robot_hydroelastic the hand) is hydroelastic."""
        return self.plant.contact_model != "point"

    def validate(self) -> "StationConfig":
        if not self.plant.time_step > 0:
            raise ConfigError("station.plant.time_step", self.plant.time_step,
                              "must be > 0 s (a discrete plant)")
        if self.plant.contact_model not in CONTACT_MODELS:
            raise ConfigError("station.plant.contact_model", self.plant.contact_model,
                              f"choose one of {', '.join(CONTACT_MODELS)}")
        if self.plant.discrete_contact_approximation not in APPROXIMATIONS:
            raise ConfigError("station.plant.discrete_contact_approximation",
                              self.plant.discrete_contact_approximation,
                              f"choose one of {', '.join(APPROXIMATIONS)}")
        if not self.stage_spacing > 0:
            raise ConfigError("station.stage_spacing", self.stage_spacing, "must be > 0 s")
        if not 0.0 <= self.object_start_depth <= 1e-3:
            raise ConfigError("station.object_start_depth", self.object_start_depth,
                              "use 0 to 0.001 m (default 2e-5)")
        if not (math.isfinite(self.object_spin_limit) and 0.0 <= self.object_spin_limit <= 1.0):
            raise ConfigError("station.object_spin_limit", self.object_spin_limit,
                              "use 0 (no cap) to 1 rad per plant step (default 0.3)")
        if self.command_interpolation not in COMMAND_INTERPOLATIONS:
            raise ConfigError("station.command_interpolation", self.command_interpolation,
                              f"choose one of {', '.join(COMMAND_INTERPOLATIONS)}")
        if self.preset not in station_presets():
            raise ConfigError("station.preset", self.preset,
                              f"choose one of {', '.join(station_presets())}")
        self.object_contact.validate()
        return self


def station_presets() -> dict[str, dict]:
    """Preset name -> its StationConfig fields (YAML data), from `sims/station_presets.yaml`."""
    global _STATION_PRESETS
    if _STATION_PRESETS is None:
        text = resources.files("coorgrasp_drake.sims").joinpath(
            "station_presets.yaml").read_text()
        _STATION_PRESETS = {name: entry or {} for name, entry in yaml.safe_load(text).items()}
    return _STATION_PRESETS


_STATION_PRESETS: dict[str, dict] | None = None


def station_preset(name: str) -> StationConfig:
    """The StationConfig of preset `name` (its fields over the StationConfig defaults)."""
    presets = station_presets()
    if name not in presets:
        raise ConfigError("station.preset", name, f"choose one of {', '.join(presets)}")
    data = {**presets[name], "preset": name}
    return load_typed_yaml(StationConfig, data=yaml.safe_dump(data)).validate()


def _merged(base: dict, over: dict) -> dict:
    """`over` on top of `base`, recursively for mappings (over's values win)."""
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(out[key], value) \
            if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


def expand_station_preset(document: dict) -> dict:
    """A scenario's YAML data with its `station.preset` fields filled in under the station
    fields it gives itself (unchanged without a preset)."""
    station = document.get("station") if isinstance(document, dict) else None
    if not isinstance(station, dict) or "preset" not in station:
        return document
    name = station["preset"]
    if name not in station_presets():
        raise ConfigError("station.preset", name,
                          f"choose one of {', '.join(station_presets())}")
    return {**document, "station": _merged(station_presets()[name], station)}


@dc.dataclass
class MujocoConfig:
    """The MuJoCo engine's global options and robot contact softness (reference 1.1)."""

    time_step: float = 0.004  # s, the reference's step
    condim: int = 4  # every geom: normal, 2 tangential and torsional friction
    hand_solimp: list[float] = dc.field(default_factory=lambda: [0.5, 0.99, 0.0001])
    hand_solref: list[float] = dc.field(default_factory=lambda: [0.005, 1.0])
    impratio: float = 10.0
    noslip_iterations: int = 2
    # One contact per convex pair, as in the reference's MuJoCo 3.3.2, where multi-contact
    # convex collision was opt-in; MuJoCo 4 enables it by default (see the engine).
    multi_ccd: bool = False

    def validate(self) -> "MujocoConfig":
        if not self.time_step > 0:
            raise ConfigError("mujoco.time_step", self.time_step, "must be > 0 s")
        if self.condim not in (1, 3, 4, 6):
            raise ConfigError("mujoco.condim", self.condim, "MuJoCo's condim is 1, 3, 4 or 6")
        if len(self.hand_solimp) != 3 or len(self.hand_solref) != 2:
            raise ConfigError("mujoco.hand_solimp", self.hand_solimp,
                              "give solimp as [dmin, dmax, width] and solref as [timeconst, "
                              "dampratio]")
        return self


START_CONTROLS = ("zero", "command")


@dc.dataclass
class EvaluationConfig:
    """The reference's start filter and success test (reference 1.4.3 and 5).

    `start_controls` (MuJoCo): the actuator controls under which the start
    filter's contact forces are solved. 'zero' is what the authors' filter
    measured (its forces come from mj_forward before any control is set: the
    position actuators pull toward q = 0; their traced init_check forces, 63 and
    241 N, are reproduced exactly only so); 'command' holds the pre-grasp, the
    physically meaningful reading. Penetration does not depend on it.
    """

    max_penetration: float = 0.005  # m, hand-object and hand-hand, at the start
    max_force: float = 1.0  # N, any hand-object contact at the start
    start_controls: str = "zero"  # one of START_CONTROLS
    success_tolerance: float = 0.1  # m: success if |z_final - z_target| < tolerance
    wrench_window: float = 0.5  # s before the lift over which the normalized wrench is averaged

    def validate(self) -> "EvaluationConfig":
        if self.start_controls not in START_CONTROLS:
            raise ConfigError("evaluation.start_controls", self.start_controls,
                              f"choose one of {', '.join(START_CONTROLS)}")
        for field in ("max_penetration", "max_force", "success_tolerance", "wrench_window"):
            value = getattr(self, field)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"evaluation.{field}", value, "must be finite and > 0")
        return self



@dc.dataclass
class GraspScenario:
    """One episode: engine, hand, plan, method, perturbation, noise and all settings.

    `plan` is a plan file (coorgrasp JSON), or `dgn:<hand>:<index>` for the
    authors' grasps in the dgn_subset (`dgn_root` or ../shared/benchmarks/dgn_subset).
    With an empty `plan` the hand's demo plan is used (the built-in hand's box).
    """

    engine: str = "drake"  # see sims/engines/registry.py
    hand: str = "builtin"
    sensing: str = "all_links"
    plan: str = ""
    dgn_root: str = ""
    method: str = "ours"
    offset: float = 0.0  # m, object shift in the table plane
    direction: int = 0  # index into PERTURBATION_DIRECTIONS
    noise: float = 0.0  # tactile noise: std = noise * |f| per axis
    seed: int = 0
    scene: SceneConfig = dc.field(default_factory=SceneConfig)
    execution: ExecutionConfig = dc.field(default_factory=ExecutionConfig)
    station: StationConfig = dc.field(default_factory=StationConfig)
    mujoco: MujocoConfig = dc.field(default_factory=MujocoConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    evaluation: EvaluationConfig = dc.field(default_factory=EvaluationConfig)

    def validate(self) -> "GraspScenario":
        if self.engine not in ENGINES:
            raise ConfigError("engine", self.engine, f"choose one of {', '.join(ENGINES)}")
        self.scene.validate()
        self.execution.validate()
        self.station.validate()
        self.mujoco.validate()
        self.controller.validate()
        self.evaluation.validate()
        if not 0 <= self.offset <= MAX_OFFSET:
            raise ConfigError("offset", self.offset, f"give a distance in m, 0 to {MAX_OFFSET} "
                              "(e.g. 0.02 for 2 cm), and a direction")
        if not 0 <= self.direction < 8:
            raise ConfigError("direction", self.direction, "use 0..7 (8 planar directions)")
        if self.noise < 0:
            raise ConfigError("noise", self.noise, "the noise scale must be >= 0")
        return self


def load_scenario(*, filename: str | None = None, data: str | None = None,
                  child_name: str | None = None,
                  defaults: GraspScenario | None = None) -> GraspScenario:
    """A GraspScenario from YAML; with neither file nor data, a shipped named scenario.

    A `station: {preset: NAME}` in the YAML sets that preset's fields (see
    `expand_station_preset`) before the fields given beside it.
    """
    if filename is None and data is None:
        data = resources.files("coorgrasp_drake.sims").joinpath(
            "grasp.scenarios.yaml").read_text()
        child_name = child_name or "Defaults"
    if data is None:
        with open(filename) as stream:
            data = stream.read()
    scenario = load_typed_yaml(GraspScenario, filename=filename,
                               data=_with_station_preset(data, child_name),
                               child_name=child_name, defaults=defaults)
    return scenario.validate()


def _with_station_preset(text: str, child_name: str | None) -> str:
    """`text` with the station preset of its entry expanded (unparsable YAML is returned as
    it is, for load_typed_yaml to report)."""
    try:
        document = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if not isinstance(document, dict) or (child_name is not None and child_name not in document):
        return text
    entry = document[child_name] if child_name is not None else document
    expanded = expand_station_preset(entry or {})
    if expanded is entry or expanded == (entry or {}):
        return text
    if child_name is None:
        return yaml.safe_dump(expanded)
    return yaml.safe_dump({**document, child_name: expanded})


def scenario_to_dict(scenario: GraspScenario) -> dict:
    """The scenario as plain YAML data (pydrake structs included), e.g. for hashing."""
    return yaml.safe_load(yaml_dump_typed(scenario))
