"""The benchmark runner: every (engine, hand, method, grasp, offset, direction, noise) episode.

    spec            BenchConfig, EpisodeSpec: ids, seeds, config hashes, enumeration
    results_folder  the results folder: file names, plan or results folder, lock, faults
    store           the rows: episodes.jsonl (read, append, resume, foreign rows)
    row_check       the check of one row of episodes.jsonl (fields and types)
    manifest        manifest.json: one record per run, the settings, how hashes are made
    provenance      what made a result: commit, software versions, machine, fp environment
    worker          one task -> one result row (never raises)
    data_on_worker  the data a worker uses, found by its own data roots
    executors       local worker processes, or Ray tasks
    runner          run_benchmark: all of the above, with a progress bar
    backfill        provenance for a results folder written before rows recorded it

Reports (`coorgrasp_drake.sims.report`) read the results through `results_folder`,
`store` and `manifest` only.
"""
from coorgrasp_drake.sims.bench import executors, spec, store, worker
from coorgrasp_drake.sims.bench.results_folder import EPISODES_FILE, MANIFEST_FILE
from coorgrasp_drake.sims.bench.runner import BenchSummary, run_benchmark
from coorgrasp_drake.sims.bench.spec import (
    BenchConfig,
    EpisodeSpec,
    enumerate_episodes,
    parse_noise,
    parse_offsets,
    split_list,
)
from coorgrasp_drake.sims.bench.store import read_rows

__all__ = [
    "EPISODES_FILE", "MANIFEST_FILE", "BenchConfig", "BenchSummary", "EpisodeSpec",
    "enumerate_episodes", "parse_noise", "parse_offsets", "read_rows", "run_benchmark",
    "executors", "spec", "split_list", "store", "worker",
]
