"""Benchmark runner scaling and worker memory: the same episodes with 1 and with 2 workers.

Runs two small dgn_subset benchmarks through `run_benchmark` (the code path of
`coorgrasp bench`) into fresh folders, once with one local worker and once
with two, and prints episodes per minute, the 1 -> 2 worker speedup and the
peak resident memory of any worker (from the rows). Targets (issue 4):
near-linear speedup, <= 0.5 GB per worker.

    python benchmarks/bench_workers.py          # ~4 min on 2 cores
    python benchmarks/bench_workers.py --quick  # fewer episodes (~1.5 min)
"""

from __future__ import annotations

import argparse
import json
import pathlib
import tempfile
import time

from coorgrasp_drake.sims.benchmark import BenchConfig, run_benchmark

CASES = {
    # MuJoCo: every grasp of two hands, 'ours', 0 and 2 cm (9 episodes per grasp)
    "mujoco, allegro + leap_tac3d, ours": BenchConfig(
        hands=("allegro", "leap_tac3d"), methods=("ours",), engines=("mujoco",)),
    # Drake: the LEAP-Tac3D hand (the heaviest meshes), 'ours', 0 and 2 cm
    "drake, leap_tac3d, ours": BenchConfig(
        hands=("leap_tac3d",), methods=("ours",), engines=("drake",), max_grasps=3),
}


def run(config: BenchConfig, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        summary = run_benchmark(config, out, workers=workers, progress=False)
        wall = time.perf_counter() - start
        rows = [json.loads(line) for line in
                (pathlib.Path(out) / "episodes.jsonl").read_text().splitlines()]
    simulated = [r for r in rows if r["status"] != "invalid_initialization"]
    return {"episodes": len(rows), "simulated": len(simulated), "wall_s": wall,
            "per_minute": 60.0 * len(rows) / wall, "statuses": summary.statuses,
            "peak_mb": max(r["peak_rss_mb"] or 0.0 for r in rows)}


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="only the first grasp per hand")
    args = parser.parse_args()
    print("| case | workers | episodes (simulated) | wall s | episodes / min | speedup "
          "| peak RSS per worker MB |")
    print("|---|---|---|---|---|---|---|")
    for name, config in CASES.items():
        if args.quick:
            config = BenchConfig(**{**config.to_json(), "max_grasps": 1})
        results = {workers: run(config, workers) for workers in (1, 2)}
        for workers, r in results.items():
            speedup = r["per_minute"] / results[1]["per_minute"]
            print(f"| {name} | {workers} | {r['episodes']} ({r['simulated']}) | {r['wall_s']:.1f} "
                  f"| {r['per_minute']:.1f} | {speedup:.2f}x | {r['peak_mb']:.0f} |", flush=True)
    print("\nTargets: near-linear 1 -> 2 worker speedup; <= 500 MB per worker.")


if __name__ == "__main__":
    main()
