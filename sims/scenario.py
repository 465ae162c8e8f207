"""Typed scenario of one grasp episode, loadable from YAML (pydrake yaml_load_typed).

A scenario names the hand, the plan, the method, the perturbation and noise,
and carries the station, controller and lift settings. Named scenarios live
in `sims/grasp.scenarios.yaml`; load one with
`load_scenario(child_name="Defaults")`, and override fields with `data=`.

This module does not use `from __future__ import annotations`: pydrake's
yaml_load_typed reads the real type annotations.
"""

import dataclasses as dc
from importlib import resources

from coorgrasp_drake.config import ControllerConfig, load_typed_yaml
from coorgrasp_drake.exceptions import ConfigError
from coorgrasp_drake.execution import LiftConfig
from coorgrasp_drake.models.scene import ObjectContact

ENGINES = ("drake", "mujoco")
CONTACT_MODELS = ("hydroelastic", "point")
APPROXIMATIONS = ("lagged", "sap", "similar", "tamsi")


@dc.dataclass
class StationConfig:
    """The simulated plant: time step, contact model, gravity on the object."""

    # 4 ms, the reference's MuJoCo step: with SAP, resting dgn objects drift < 0.04 mm over 2 s
    # (as at 2 ms) and a Shadow grasp runs at 0.6-0.7x real time instead of 1.1x.
    time_step: float = 0.004
    contact_model: str = "hydroelastic"  # or 'point' (the fast option for bulk runs)
    # SAP: under "lagged" a grasped object slowly slipped out of the Shadow hand during the
    # lift (dgn_subset shadow grasp 1) while SAP held it; SAP also creeps less at rest.
    discrete_contact_approximation: str = "sap"
    gravity: float = 10.0  # m/s^2 on the object only (the reference uses g = 10)
    # Robot geometry as rigid hydroelastic, so hand-object contacts are hydroelastic surfaces
    # (False: they fall back to point contact against the compliant object).
    robot_hydroelastic: bool = True
    robot_resolution_hint: float = 0.004  # m, mesh size of the robot's curved primitives
    # Object and table contact settings; their `model` is always `contact_model` above.
    object_contact: ObjectContact = dc.field(default_factory=ObjectContact)

    def validate(self) -> "StationConfig":
        if not self.time_step > 0:
            raise ConfigError("station.time_step", self.time_step, "must be > 0 s")
        if self.contact_model not in CONTACT_MODELS:
            raise ConfigError("station.contact_model", self.contact_model,
                              f"choose one of {', '.join(CONTACT_MODELS)}")
        if self.discrete_contact_approximation not in APPROXIMATIONS:
            raise ConfigError("station.discrete_contact_approximation",
                              self.discrete_contact_approximation,
                              f"choose one of {', '.join(APPROXIMATIONS)}")
        return self


@dc.dataclass
class EvaluationConfig:
    """The reference's start filter and success test (reference 1.4.3 and 5)."""

    max_penetration: float = 0.005  # m, hand-object and hand-hand, at the start
    max_force: float = 1.0  # N, any hand-object contact at the start
    success_tolerance: float = 0.1  # m: success if |z_final - z_target| < tolerance
    wrench_window: float = 0.5  # s before the lift over which the normalized wrench is averaged


@dc.dataclass
class GraspScenario:
    """One episode: hand, plan, method, perturbation, noise and all settings.

    `plan` is a plan file (coorgrasp JSON), or `dgn:<hand>:<index>` for the
    authors' grasps in the dgn_subset (`dgn_root` or ../shared/benchmarks/dgn_subset).
    With an empty `plan` the hand's demo plan is used (the built-in hand's box).
    """

    engine: str = "drake"  # or 'mujoco' (the cross-check harness)
    hand: str = "builtin"
    sensing: str = "all_links"
    plan: str = ""
    dgn_root: str = ""
    method: str = "ours"
    offset: float = 0.0  # m, object shift in the table plane
    direction: int = 0  # index into PERTURBATION_DIRECTIONS
    noise: float = 0.0  # tactile noise: std = noise * |f| per axis
    seed: int = 0
    station: StationConfig = dc.field(default_factory=StationConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    lift: LiftConfig = dc.field(default_factory=LiftConfig)
    evaluation: EvaluationConfig = dc.field(default_factory=EvaluationConfig)

    def validate(self) -> "GraspScenario":
        if self.engine not in ENGINES:
            raise ConfigError("engine", self.engine, f"choose one of {', '.join(ENGINES)}")
        self.station.validate()
        self.controller.validate()
        if self.offset < 0:
            raise ConfigError("offset", self.offset, "give a distance >= 0 m and a direction")
        if not 0 <= self.direction < 8:
            raise ConfigError("direction", self.direction, "use 0..7 (8 planar directions)")
        if self.noise < 0:
            raise ConfigError("noise", self.noise, "the noise scale must be >= 0")
        return self


def load_scenario(*, filename: str | None = None, data: str | None = None,
                  child_name: str | None = None,
                  defaults: GraspScenario | None = None) -> GraspScenario:
    """A GraspScenario from YAML; with neither file nor data, a shipped named scenario."""
    if filename is None and data is None:
        data = resources.files("coorgrasp_drake.sims").joinpath(
            "grasp.scenarios.yaml").read_text()
        child_name = child_name or "Defaults"
    scenario = load_typed_yaml(GraspScenario, filename=filename, data=data,
                               child_name=child_name, defaults=defaults)
    return scenario.validate()
