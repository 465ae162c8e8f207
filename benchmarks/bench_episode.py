"""Wall time per Drake episode, real-time factor and peak memory, per hand and contact model.

Each (hand, contact model) runs in its own process (so peak RSS is that
configuration's own), executes a few grasps with 'ours' (the built-in hand's
demo box; the first dgn_subset grasps for Shadow and Allegro), and reports
build time, wall time per episode, simulated time, real-time factor
(wall / simulated; <= 1 is faster than real time) and peak resident memory.
Target (issue 3): an episode no slower than real time.

    python benchmarks/bench_episode.py               # ~2 min on 2 cores
    python benchmarks/bench_episode.py --episodes 1 --hands builtin
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import platform
import resource
import statistics
import time

CASES = {"builtin": None, "allegro": "allegro", "shadow": "shadow"}


def _measure(hand: str, contact: str, episodes: int, queue) -> None:
    from coorgrasp_drake.models import assemble_hand
    from coorgrasp_drake.runtime import single_threaded_blas
    from coorgrasp_drake.sims.episode import run_episode
    from coorgrasp_drake.sims.plans import builtin_top_grasp, dgn_grasps
    from coorgrasp_drake.sims.scenario import GraspScenario

    single_threaded_blas()
    start = time.perf_counter()
    assembled = assemble_hand(hand)
    assemble_s = time.perf_counter() - start
    grasps = [builtin_top_grasp()] * episodes if hand == "builtin" else \
        [g for g in dgn_grasps(hand)[1:]][:episodes]
    rows = []
    for grasp in grasps:
        scenario = GraspScenario(hand=hand)
        scenario.station.contact_model = contact
        result = run_episode(scenario, grasp=grasp, hand=assembled)
        rows.append(result.row())
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    queue.put({"hand": hand, "contact": contact, "assemble_s": assemble_s, "rows": rows,
               "peak_mb": peak_mb})


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--hands", default="builtin,allegro,shadow")
    parser.add_argument("--contacts", default="hydroelastic,point")
    args = parser.parse_args()
    context = mp.get_context("spawn")
    results = []
    for hand in args.hands.split(","):
        for contact in args.contacts.split(","):
            queue = context.Queue()
            process = context.Process(target=_measure, args=(hand, contact, args.episodes, queue))
            process.start()
            results.append(queue.get())
            process.join()
            r = results[-1]
            print(f"  done {hand} / {contact}: {len(r['rows'])} episodes", flush=True)
    print(f"\n## Drake episodes with 'ours' ({platform.machine()}, "
          f"Python {platform.python_version()}, one process per row)\n")
    print("| hand | contact | episodes | statuses | build s | wall s / episode (median) "
          "| simulated s | real-time factor (median, max) | solver ms / tick | peak RSS MB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in results:
        rows = r["rows"]
        walls = [row["wall_s"] for row in rows]
        sims = [row["sim_s"] for row in rows]
        rtf = [row["real_time_factor"] for row in rows if row["real_time_factor"]]
        solver = [row["solver_ms_mean"] for row in rows if row["solver_ms_mean"]]
        statuses = ",".join(sorted({row["status"] for row in rows}))
        print(f"| {r['hand']} | {r['contact']} | {len(rows)} | {statuses} "
              f"| {statistics.median(row['build_s'] for row in rows):.2f} "
              f"| {statistics.median(walls):.2f} | {statistics.median(sims):.1f} "
              f"| {statistics.median(rtf):.2f}, {max(rtf):.2f} "
              f"| {statistics.mean(solver):.2f} | {r['peak_mb']:.0f} |")
    print("\nTarget: real-time factor <= 1 (an 8 s episode in <= 8 s wall).")
    print(json.dumps([{k: v for k, v in r.items() if k != "rows"} for r in results]))


if __name__ == "__main__":
    main()
