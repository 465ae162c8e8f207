"""coorgrasp: command-line entry point.

    coorgrasp demo [--hand builtin] [--method ours] [--offset 0.02 --direction 0]
                   [--noise 0.1] [--html replay.html] [--plot episode.png] [--meshcat]

runs one grasp end to end in the Drake station and prints a one-line result.
Scenario settings come from a YAML file (--scenario FILE, --scenario-name NAME)
and YAML overrides (--scenario-text '{station: {contact_model: point}}'), as
Drake's hardware_sim does; the flags above override both.
"""

from __future__ import annotations

import argparse
import pathlib
import sys


def _object(text: str):
    """'box:0.06,0.06,0.08' -> ObjectDescription."""
    from coorgrasp_drake.plan_io import ObjectDescription

    shape, _, numbers = text.partition(":")
    try:
        size = tuple(float(v) for v in numbers.split(",")) if numbers else ()
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--object {text!r}: use SHAPE:SIZES, e.g. box:0.06,0.06,0.08 or "
            "cylinder:0.03,0.1 (m)") from None
    return ObjectDescription(shape, size, name=text.replace(":", "_").replace(",", "x"))


def _add_demo_parser(subparsers) -> None:
    demo = subparsers.add_parser("demo", help="run one grasp end to end (Drake, offline)",
                                 description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    demo.add_argument("--scenario", help="YAML file of GraspScenario entries")
    demo.add_argument("--scenario-name", help="entry of the scenario file (default: Defaults)")
    demo.add_argument("--scenario-text", default="{}", help="YAML overrides of the scenario")
    demo.add_argument("--hand", help="builtin, shadow, allegro, leap or a hand-spec YAML path")
    demo.add_argument("--plan", help="plan JSON file or dgn:<hand>:<index>")
    demo.add_argument("--object", type=_object,
                      help="built-in hand only: plan a top grasp of SHAPE:SIZES (m)")
    demo.add_argument("--method", help="ours, open_loop, feedback, no_arm, independent_forces")
    demo.add_argument("--offset", type=float, help="object position error, m (e.g. 0.02)")
    demo.add_argument("--direction", type=int, help="direction of the offset, 0..7")
    demo.add_argument("--noise", type=float, help="tactile noise scale (std = scale * |f|)")
    demo.add_argument("--seed", type=int, help="random seed of the tactile noise")
    demo.add_argument("--contact", choices=("hydroelastic", "point"), help="contact model")
    demo.add_argument("--html", type=pathlib.Path, help="write a self-contained Meshcat replay")
    demo.add_argument("--plot", type=pathlib.Path, help="write the Fig. 10 style PNG")
    demo.add_argument("--meshcat", action="store_true", help="serve a live Meshcat view")
    demo.add_argument("--json", type=pathlib.Path, help="write the result row as JSON")


def _scenario_from_args(args):
    from coorgrasp_drake.sims.scenario import load_scenario

    if args.scenario:
        scenario = load_scenario(filename=args.scenario, child_name=args.scenario_name)
    else:
        scenario = load_scenario(child_name=args.scenario_name or "Defaults")
    scenario = load_scenario(data=args.scenario_text, defaults=scenario)
    for field in ("hand", "plan", "method", "offset", "direction", "noise", "seed"):
        value = getattr(args, field)
        if value is not None:
            setattr(scenario, field, value)
    if args.contact:
        scenario.station.contact_model = args.contact
    return scenario.validate()


def demo(args) -> int:
    from coorgrasp_drake.runtime import single_threaded_blas
    from coorgrasp_drake.sims.episode import run_episode
    from coorgrasp_drake.sims.plans import builtin_top_grasp, resolve_plan

    single_threaded_blas()
    scenario = _scenario_from_args(args)
    grasp = None
    if args.object is not None:
        if scenario.hand != "builtin":
            print("--object plans for the built-in hand only; give --plan for other hands",
                  file=sys.stderr)
            return 2
        grasp = builtin_top_grasp(args.object)
    grasp = grasp or resolve_plan(scenario)
    meshcat = None
    if args.meshcat or args.html:
        from pydrake.geometry import StartMeshcat

        meshcat = StartMeshcat()
    result = run_episode(scenario, grasp=grasp, meshcat=meshcat)
    print(f"{result.status} | {result.method} on {result.hand}: {result.name} | "
          f"pos {result.pos_err_mm:.1f} mm, rot {result.rot_err_deg:.1f} deg, "
          f"wrench {result.norm_wrench:.2f}, lift {100 * result.lift_height:.1f} cm | "
          f"{result.ticks} ticks, {result.wall_s:.1f} s wall for {result.sim_s:.1f} s simulated"
          + (f" | {result.message.splitlines()[0]}" if result.message else ""))
    if args.html:
        args.html.parent.mkdir(parents=True, exist_ok=True)
        args.html.write_text(meshcat.StaticHtml())
        print(f"replay: {args.html}")
    if args.plot and result.series.t:
        from coorgrasp_drake.sims.plots import plot_episode

        plot_episode(result, args.plot,
                     balance_threshold=scenario.controller.phase.balance_threshold)
        print(f"plot: {args.plot}")
    if args.json:
        args.json.write_text(result.to_json())
    return 0 if result.status in ("success", "failure", "invalid_initialization") else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="coorgrasp", description=__doc__,
                                     formatter_class=argparse.RawTextHelpFormatter)
    subparsers = parser.add_subparsers(dest="command", required=True)
    _add_demo_parser(subparsers)
    args = parser.parse_args(argv)
    if args.command == "demo":
        return demo(args)
    parser.error(f"unknown command {args.command}")
    return 2


if __name__ == "__main__":
    sys.exit(main())
