"""What the station's SpinLimit costs per plant step, and what it prevents.

One free asymmetric body (no gravity, no contact) in a discrete plant, with and without
SpinLimit feeding the plant's applied generalized force input: microseconds per step while
the body turns slowly (the cap idle: every step of a normal episode), and the body's angular
speed after 30 steps when it starts at 108 rad/s (Drake's explicit gyroscopic update
diverges at 10 ms without the cap).

    python benchmarks/bench_spin_limit.py          # a few seconds
"""

from __future__ import annotations

import time

import numpy as np
from pydrake.multibody.math import SpatialVelocity
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import RotationalInertia, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from coorgrasp_drake.systems.spin_limit import SpinLimit


def spinning(time_step: float, w0: float, capped: bool):
    """A simulator of the body spinning at w0 rad/s, the cap at 0.3 rad per step if capped."""
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=time_step), builder)
    instance = plant.AddModelInstance("object")
    body = plant.AddRigidBody("object", instance, SpatialInertia.MakeFromCentralInertia(
        0.1, [0.01, 0.0, 0.0], RotationalInertia(2e-5, 3e-5, 4.5e-5)))
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    plant.Finalize()
    if capped:
        limit = builder.AddSystem(SpinLimit(plant, body, 0.3 / time_step))
        builder.Connect(plant.get_state_output_port(instance), limit.body_state_port)
        builder.Connect(limit.generalized_force_port,
                        plant.get_applied_generalized_force_input_port())
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    w = w0 * np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    plant.SetFreeBodySpatialVelocity(plant_context, body, SpatialVelocity(w, [0.1, 0.0, 0.0]))
    simulator = Simulator(diagram, context)
    simulator.Initialize()
    return simulator, body, plant_context


def us_per_step(time_step: float, capped: bool, steps: int = 4000) -> float:
    simulator, _, _ = spinning(time_step, 5.0, capped)
    simulator.AdvanceTo(10 * time_step)
    start = time.perf_counter()
    simulator.AdvanceTo((10 + steps) * time_step)
    return 1e6 * (time.perf_counter() - start) / steps


def speed_after(time_step: float, capped: bool, steps: int = 30) -> float:
    simulator, body, plant_context = spinning(time_step, 108.0, capped)
    try:
        simulator.AdvanceTo(steps * time_step)
    except RuntimeError:
        return float("inf")
    return float(np.linalg.norm(body.EvalSpatialVelocityInWorld(plant_context).rotational()))


def main():
    print("| step | cap | us per plant step (idle cap) | |w| after 30 steps from 108 rad/s |")
    print("|---|---|---|---|")
    for time_step in (0.005, 0.01):
        for capped in (False, True):
            cost = min(us_per_step(time_step, capped) for _ in range(3))
            print(f"| {1e3 * time_step:g} ms | {'0.3 rad/step' if capped else 'off'} | "
                  f"{cost:.1f} | {speed_after(time_step, capped):.4g} rad/s |")


if __name__ == "__main__":
    main()
