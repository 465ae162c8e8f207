"""The results store of a benchmark folder: episodes.jsonl, resume, and manifest.json.

Each finished episode is one JSON line of RESULTS/episodes.jsonl, appended with
flush + fsync, so a killed run loses nothing it finished. A rerun skips the
ids already in the file with the same config hash, drops an unterminated last
line, and refuses ids whose hash differs (use another --out, or `force`).
RESULTS/manifest.json records versions, machine, config, seeds and the start
and end of every run. One run at a time may write a folder: `results_lock`
holds RESULTS/.lock (an OS file lock, gone when its process ends) and names
the holder to anyone else. Reports read the rows through `read_rows` only.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import fcntl
import json
import math
import os
import pathlib
import platform
import subprocess
import sys
import time
from collections.abc import Iterable, Sequence
from importlib import metadata

from coorgrasp_drake.exceptions import ConfigError, InvalidInput

EPISODES_FILE = "episodes.jsonl"
MANIFEST_FILE = "manifest.json"
LOCK_FILE = ".lock"
FORMAT = "coorgrasp-bench/1"


def json_safe(value):
    """`value` with NaN and infinities as None and numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


@contextlib.contextmanager
def results_lock(out: pathlib.Path):
    """Hold OUT/.lock for a run; ConfigError naming the holder if another run has it."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / LOCK_FILE
    handle = path.open("a+")
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.seek(0)
        holder = handle.read().strip() or "another process"
        handle.close()
        raise ConfigError("--out", str(out), f"another `coorgrasp bench` is writing there "
                          f"({holder}); wait for it to finish, or use another --out") from None
    try:
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()} on {platform.node()}, started {_now()}: "
                     f"{' '.join(sys.argv[:3])} ...\n")
        handle.flush()
        yield
    finally:
        handle.close()  # releases the lock


# -- the rows ---------------------------------------------------------------------------------
def read_rows(path: pathlib.Path, *, repair: bool = False) -> list[dict]:
    """Rows of an episodes.jsonl; an unterminated last line (a kill mid-write) is ignored.

    With `repair` the file is truncated after its last complete line, so rows
    appended next start on a line of their own. A complete line that is not
    JSON raises InvalidInput (the file was edited or damaged).
    """
    path = pathlib.Path(path)
    if not path.is_file():
        return []
    data = path.read_bytes()
    complete = data.rfind(b"\n") + 1
    rows = []
    for number, line in enumerate(data[:complete].splitlines(), start=1):
        if not line.strip():
            continue
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            raise InvalidInput(f"{path}: line {number} is not JSON; delete that line (its "
                               "episode reruns) or use another --out") from None
    if repair and complete < len(data):
        with path.open("r+b") as handle:
            handle.truncate(complete)
            handle.flush()
            os.fsync(handle.fileno())
    return rows


def write_rows_atomically(path: pathlib.Path, rows: Iterable[dict]) -> None:
    """Replace `path` with `rows` (temp file + fsync + rename)."""
    temporary = path.with_suffix(path.suffix + ".tmp")
    with temporary.open("w") as handle:
        for row in rows:
            handle.write(json.dumps(row, allow_nan=False) + "\n")
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)


def append_row(handle, row: dict) -> None:
    """Append one row to an open episodes.jsonl, flushed and fsynced (a kill loses no row)."""
    handle.write(json.dumps(json_safe(row), allow_nan=False) + "\n")
    handle.flush()
    os.fsync(handle.fileno())


@dc.dataclass
class ResumePlan:
    """Which episodes still have to run, and what the file already holds."""

    todo: list  # EpisodeSpec
    done: int  # episodes of this config already in the file
    dropped: int  # rows removed (force, retry_errors)


def resume_counts(specs: Sequence, path: pathlib.Path) -> tuple[int, int]:
    """(finished, stale): ids of `specs` in the file with the same and with another hash.

    Reads only (for --dry-run); plan_resume is what repairs and rewrites the file.
    """
    hashes = {row.get("id"): row.get("config_hash") for row in read_rows(path)}
    finished = sum(1 for spec in specs if hashes.get(spec.id) == spec.config_hash)
    stale = sum(1 for spec in specs if spec.id in hashes and hashes[spec.id] != spec.config_hash)
    return finished, stale


def plan_resume(specs: Sequence, path: pathlib.Path, *, force: bool = False,
                retry_errors: bool = False) -> ResumePlan:
    """Compare the file with `specs`: skip finished ids, refuse (or with `force` drop) stale ones.

    Rows whose id is not among `specs` (e.g. other hands of an earlier run) are kept.
    """
    rows = read_rows(path, repair=True)
    wanted = {spec.id: spec for spec in specs}
    stale = [row for row in rows if row.get("id") in wanted
             and row.get("config_hash") != wanted[row["id"]].config_hash]
    if stale and not force:
        example = stale[0]
        raise ConfigError("--out", str(path.parent), (
            f"{len(stale)} of its episodes were run with other settings (e.g. {example['id']}: "
            f"config hash {example.get('config_hash')} != {wanted[example['id']].config_hash}); "
            "use another --out, or --force to rerun those episodes with the new settings"))

    stale_ids = {row["id"] for row in stale}

    def keep(row):
        if row.get("id") in stale_ids:
            return False
        return not (retry_errors and row.get("id") in wanted and row.get("status") == "error")

    kept, seen = [], set()
    for row in rows:
        if keep(row) and row.get("id") not in seen:
            kept.append(row)
            seen.add(row.get("id"))
    if len(kept) != len(rows):
        write_rows_atomically(path, kept)
    todo = [spec for spec in specs if spec.id not in seen]
    return ResumePlan(todo, len(specs) - len(todo), len(rows) - len(kept))


# -- the manifest -----------------------------------------------------------------------------
def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _git_revision() -> dict:
    """The source tree's commit and whether it has uncommitted changes (None outside git)."""
    root = pathlib.Path(__file__).resolve().parents[2]  # sims/bench/store.py -> the tree
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=root, capture_output=True,
                               text=True, timeout=10, check=True).stdout.strip() != ""
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def software_versions() -> dict:
    """Versions of Python, this package and the simulators and numeric libraries."""
    names = ("coorgrasp-drake", "drake", "mujoco", "numpy", "scipy", "ray")
    return {"python": platform.python_version(), **{name: _version(name) for name in names},
            "git": _git_revision()}


def machine_info() -> dict:
    """Platform, CPU count (and the CPUs this process may use), memory in GB."""
    info = {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor(), "node": platform.node(),
            "cpu_count": os.cpu_count()}
    if hasattr(os, "sched_getaffinity"):
        info["usable_cpus"] = len(os.sched_getaffinity(0))
    try:
        meminfo = pathlib.Path("/proc/meminfo").read_text().split()
        info["memory_gb"] = round(int(meminfo[meminfo.index("MemTotal:") + 1]) / 2**20, 2)
    except (OSError, ValueError, IndexError):
        info["memory_gb"] = None
    return info


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def write_json_atomically(path: pathlib.Path, data: dict) -> None:
    temporary = path.with_suffix(path.suffix + ".tmp")
    temporary.write_text(json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
    os.replace(temporary, path)


def start_manifest(out: pathlib.Path, config, executor: dict, n_planned: int,
                   resume: ResumePlan, settings: dict, settings_digest: str) -> dict:
    """Write manifest.json with this run appended to `runs`; returns the run entry.

    `config` is the run's BenchConfig; `settings` the shared scenario settings and
    `settings_digest` their hash.
    """
    path = out / MANIFEST_FILE
    manifest = json.loads(path.read_text()) if path.is_file() else {"format": FORMAT, "runs": []}
    run = {"start": _now(), "start_unix": time.time(), "end": None, "end_unix": None,
           "executor": executor, "config": config.to_json(), "episodes_planned": n_planned,
           "episodes_already_done": resume.done, "rows_dropped": resume.dropped,
           "episodes_to_run": len(resume.todo), "episodes_run": 0, "statuses": {},
           "command": sys.argv}
    manifest.update(
        format=FORMAT, config=config.to_json(), scenario_settings=settings,
        seeds={"base": config.seed, "episode_seed": "int.from_bytes(sha256(f'{base}:{id}')"
               "[:4], 'little') & 0x7FFFFFFF"},
        settings_hash=settings_digest,
        config_hash="sha256 of {settings: scenario_settings, "
                    "plan: plan without mesh_dir and meta}[:16]",
        versions=software_versions(), machine=machine_info())
    manifest["runs"].append(run)
    write_json_atomically(path, manifest)
    return run


def finish_manifest(out: pathlib.Path, run: dict) -> None:
    """Record the end, the episode counts and the throughput of the run in manifest.json."""
    path = out / MANIFEST_FILE
    manifest = json.loads(path.read_text())
    run["end"], run["end_unix"] = _now(), time.time()
    elapsed = run["end_unix"] - run["start_unix"]
    cores = run["executor"].get("cores") or 1
    run["elapsed_s"] = elapsed
    run["episodes_per_core_minute"] = (run["episodes_run"] / (elapsed / 60 * cores)
                                       if elapsed > 0 else None)
    manifest["runs"][-1] = run
    write_json_atomically(path, manifest)


