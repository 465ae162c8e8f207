"""The results store of a benchmark folder: episodes.jsonl, resume, and manifest.json.

Each finished episode is one JSON line of RESULTS/episodes.jsonl, appended with
flush + fsync, so a killed run loses nothing it finished. Every line is checked
when read (`row_check`): a damaged or edited line is one error naming the file,
the line and the field (delete that line: its episode reruns); an unterminated
last line (a kill mid-write) is ignored, and dropped by the next `bench` run.

Resume: a rerun skips the ids already in the file whose config hash, seed and
engine version (the installed one) are what this run would make, and refuses the
ids that differ in any of them (use another --out, or `force` to rerun them).
Rows whose id this run does not make (e.g. other hands of an earlier run) are
kept. A row not written by a run the manifest records (its `run_id`, or for
older rows its `settings_hash`, unknown to the manifest: copied in from
elsewhere) is a foreign row: bench keeps it and counts it if it matches, and
says how many there are (`ResumePlan.foreign`, `foreign_rows`).

RESULTS/manifest.json (format coorgrasp-bench/1): `runs`, one entry per run with
its own `id`, config, settings_hash, versions (git commit and dirty flag), machine
and the driver's fp_env, start, end, `outcome` ("running", "completed",
"interrupted" or "error: <line>") and episode counts; `settings`, every scenario
settings a row of the folder refers to, by settings_hash; `latest_run`, the id of
the last run; `hashes`, how hashes and seeds are made. A manifest that is not
readable stops bench (move it away: the rows are safe); reports read it with
`read_manifest`, which never raises. One run at a time may write a folder:
`results_lock` holds RESULTS/.lock (an OS file lock, gone when its process ends).

Faults of the folder (disk full, file too large, no permission, a folder where a
file should be, --out a file) raise ResultsIOError naming the path and the fix;
no temporary file is left, and the rows already written stay.
"""

from __future__ import annotations

import contextlib
import dataclasses as dc
import errno
import fcntl
import json
import math
import os
import pathlib
import platform
import sys
import time
from collections.abc import Iterable, Sequence

from coorgrasp_drake.atomic_files import write_text_atomically
from coorgrasp_drake.exceptions import ConfigError, InvalidInput, ResultsIOError
from coorgrasp_drake.plan_io import FORMAT as PLAN_FORMAT
from coorgrasp_drake.sims.bench.provenance import (  # noqa: F401 - re-exported
    engine_version,
    fp_environment,
    machine_info,
    software_versions,
)
from coorgrasp_drake.sims.bench.row_check import check_row

EPISODES_FILE = "episodes.jsonl"
MANIFEST_FILE = "manifest.json"
LOCK_FILE = ".lock"
FORMAT = "coorgrasp-bench/1"
ERROR_STATUS = "error"
HASHES = {
    "config_hash": "sha256 of {settings: settings[settings_hash], "
                   "plan: plan without mesh_dir and meta}[:16]",
    "settings_hash": "sha256 of the scenario settings (sorted-key JSON)[:16]",
    "episode_seed": "int.from_bytes(sha256(f'{base}:{id}')[:4], 'little') & 0x7FFFFFFF, "
                    "base = the run's config.seed",
}
# Top-level keys of manifests written before each run carried its own record: they
# described the latest run only, and are kept under LEGACY_KEY.
LEGACY_TOP_LEVEL = ("config", "scenario_settings", "settings_hash", "config_hash", "seeds",
                    "versions", "machine")
LEGACY_KEY = "latest_run_before_per_run_records"


class InvalidRow(InvalidInput):
    """A line of episodes.jsonl is not a valid row (the message names file, line, field)."""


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


# -- faults of the folder ---------------------------------------------------------------------
_FIXES = {
    errno.ENOSPC: "the disk is full: free space (or give --out on another disk) and rerun",
    errno.EDQUOT: "the disk quota is used up: free space (or give --out elsewhere) and rerun",
    errno.EFBIG: "the file is too large for this file system or the file-size limit "
                 "(ulimit -f): raise the limit or give --out elsewhere, and rerun",
    errno.EACCES: "no permission to write there: make the folder writable or give another "
                  "--out, and rerun",
    errno.EPERM: "no permission to write there: make the folder writable or give another "
                 "--out, and rerun",
    errno.EROFS: "the file system is read-only: give another --out and rerun",
    errno.EISDIR: "is a folder where a file should be: move it away and rerun",
    errno.ENOTDIR: "a part of the path is a file, not a folder: give --out a folder",
    errno.EEXIST: "is a file, not a folder: give --out a folder",
}
RESUMES = "; the rows already written are kept and the rerun resumes"


def io_error(path, error: OSError) -> ResultsIOError:
    """ResultsIOError naming `path` (or the error's own file) and the fix for `error`."""
    where = error.filename or path
    fix = _FIXES.get(error.errno, "check the folder, or give another --out, and rerun")
    return ResultsIOError(where, f"{error.strerror or type(error).__name__} ({fix}{RESUMES})")


@contextlib.contextmanager
def results_io(path):
    """Turn an OSError inside the block into ResultsIOError naming `path` and the fix."""
    try:
        yield
    except OSError as error:
        raise io_error(path, error) from None


def _require_file_or_nothing(path: pathlib.Path) -> None:
    if path.exists() and not path.is_file():
        raise ResultsIOError(path, "is a folder (or another non-file) where a file should be: "
                             "move it away and rerun")


def is_plan_folder(folder: pathlib.Path) -> bool:
    """Whether `folder` holds coorgrasp plan files (format coorgrasp-plan/1)."""
    for path in sorted(folder.glob("*.json"))[:20]:
        if path.name == MANIFEST_FILE or not path.is_file():
            continue
        with contextlib.suppress(OSError, ValueError, RecursionError):
            if path.stat().st_size < 4_000_000:
                data = json.loads(path.read_bytes())
                if isinstance(data, dict) and (data.get("format") == PLAN_FORMAT
                                               or "q_grasp" in data):
                    return True
    return False


def is_results_folder(folder: pathlib.Path) -> bool:
    """Whether `folder` holds a benchmark's results (episodes.jsonl or a bench manifest)."""
    if (folder / EPISODES_FILE).exists():
        return True
    manifest = read_manifest(folder / MANIFEST_FILE)
    return manifest is not None and manifest.get("format") == FORMAT


def check_results_folder(out: pathlib.Path) -> dict | None:
    """Refuse an --out that cannot take results (one line each); returns its manifest.

    `out` a file, a folder of plans, episodes.jsonl or manifest.json not a file, a
    manifest that is not a coorgrasp-bench manifest.
    """
    out = pathlib.Path(out)
    with results_io(out):
        if out.exists() and not out.is_dir():
            raise ResultsIOError(out, "is a file, not a folder: give --out a folder (new, or "
                                 "the results folder of an earlier run)")
        if out.is_dir() and is_plan_folder(out):
            raise ConfigError("--out", str(out), "it is a plan folder (coorgrasp plan files, "
                              "format coorgrasp-plan/1): give it to --grasps, and --out another "
                              "folder")
        _require_file_or_nothing(out / EPISODES_FILE)
        return load_manifest(out / MANIFEST_FILE)


@contextlib.contextmanager
def results_lock(out: pathlib.Path):
    """Hold OUT/.lock for a run; ConfigError naming the holder if another run has it."""
    out = pathlib.Path(out)
    path = out / LOCK_FILE
    with results_io(out):
        if out.exists() and not out.is_dir():
            raise ResultsIOError(out, "is a file, not a folder: give --out a folder")
        out.mkdir(parents=True, exist_ok=True)
        _require_file_or_nothing(path)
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
        with contextlib.suppress(OSError):  # the holder's note is a courtesy (a full disk)
            handle.seek(0)
            handle.truncate()
            handle.write(f"pid {os.getpid()} on {platform.node()}, started {_now()}: "
                         f"{' '.join(sys.argv[:3])} ...\n")
            handle.flush()
        yield
    finally:
        with contextlib.suppress(OSError):
            handle.close()  # releases the lock


# -- the rows ---------------------------------------------------------------------------------
def _bad_line(path: pathlib.Path, number: int, what: str) -> InvalidRow:
    return InvalidRow(f"{path}: line {number}: {what}; delete that line (its episode reruns) "
                      "or use another --out")


def parse_line(line: bytes, path: pathlib.Path, number: int) -> dict:
    """One complete line of episodes.jsonl as a checked row (InvalidRow naming the field)."""
    try:
        text = line.decode("utf-8")
    except UnicodeDecodeError as error:
        raise _bad_line(path, number, f"is not UTF-8 text (byte {error.start})") from None
    try:
        row = json.loads(text)
    except RecursionError:
        raise _bad_line(path, number, "is nested too deeply to be a row") from None
    except ValueError as error:  # not JSON, or an integer of more than 4300 digits
        raise _bad_line(path, number, f"is not JSON ({str(error)[:80]})") from None
    problem = check_row(row)
    if problem is not None:
        field, why = problem
        where = f" ({row['id'][:120]})" if isinstance(row, dict) and field != "id" and \
            isinstance(row.get("id"), str) else ""
        name = field if field == "the row" else f"field {field!r}"
        raise _bad_line(path, number, f"{name}{where} {why}")
    return row


def read_rows(path: pathlib.Path, *, repair: bool = False) -> list[dict]:
    """The checked rows of an episodes.jsonl ([] if it does not exist); an unterminated last
    line (a kill mid-write) is ignored.

    With `repair` the file is truncated after its last complete line, so rows
    appended next start on a line of their own. A complete line that is not a
    valid row raises InvalidRow (the file was edited or damaged); a read fault
    ResultsIOError.
    """
    path = pathlib.Path(path)
    with results_io(path):
        if not path.exists():
            return []
        _require_file_or_nothing(path)
        data = path.read_bytes()
    complete = data.rfind(b"\n") + 1
    rows = [parse_line(line, path, number)
            for number, line in enumerate(data[:complete].split(b"\n"), start=1)
            if line.strip()]
    if repair and complete < len(data):
        with results_io(path), path.open("r+b") as handle:
            handle.truncate(complete)
            handle.flush()
            os.fsync(handle.fileno())
    return rows


def write_rows_atomically(path: pathlib.Path, rows: Iterable[dict]) -> None:
    """Replace `path` with `rows` (coorgrasp_drake.atomic_files; no temp file left)."""
    text = "".join(json.dumps(row, allow_nan=False) + "\n" for row in rows)
    with results_io(path):
        write_text_atomically(path, text)


def open_rows(path: pathlib.Path):
    """episodes.jsonl opened for appending (ResultsIOError on a fault)."""
    with results_io(path):
        _require_file_or_nothing(path)
        return path.open("a")


def append_row(handle, row: dict) -> None:
    """Append one row to an open episodes.jsonl, flushed and fsynced (a kill loses no row).

    On a fault the file is cut back to where the row began (no partial line) and
    ResultsIOError names it.
    """
    line = json.dumps(json_safe(row), allow_nan=False) + "\n"
    start = handle.tell()
    try:
        handle.write(line)
        handle.flush()
        os.fsync(handle.fileno())
    except OSError as error:
        with contextlib.suppress(OSError, ValueError):
            handle.truncate(start)
        raise io_error(handle.name, error) from None


@dc.dataclass
class ResumePlan:
    """Which episodes still have to run, and what the file already holds."""

    todo: list  # EpisodeSpec
    done: int  # episodes of this config already in the file
    dropped: int  # rows removed (force, retry_errors)
    foreign: int = 0  # rows not written by a run of the manifest (kept)
    foreign_example: str = ""


def installed_engine_versions(specs: Sequence) -> dict[str, str]:
    """{engine: its installed version} for the engines of `specs`."""
    return {engine: engine_version(engine) for engine in sorted({s.engine for s in specs})}


def stale_field(row: dict, spec, versions: dict[str, str]) -> tuple[str, object, object] | None:
    """(field, the row's value, this run's) if `row` is not what `spec` would make now.

    Keys: the config hash (settings and plan), the episode seed, and the engine version
    (not for error rows, which hold no result and rerun with --retry-errors).
    """
    if row.get("config_hash") != spec.config_hash:
        return "config_hash", row.get("config_hash"), spec.config_hash
    if row.get("seed") != spec.seed:
        return "seed", row.get("seed"), spec.seed
    if row.get("status") != ERROR_STATUS and \
            row.get("engine_version") != versions.get(spec.engine):
        return "engine_version", row.get("engine_version"), versions.get(spec.engine)
    return None


_FLAG_OF_STALE = {"config_hash": "--scenario-text or the plans", "seed": "--seed",
                  "engine_version": "the engine version"}


def resume_counts(specs: Sequence, path: pathlib.Path, *,
                  retry_errors: bool = False) -> tuple[int, int]:
    """(finished, stale): ids of `specs` in the file as this run would make them, and
    otherwise. With `retry_errors` an error row is not finished (it would rerun).

    Reads only (for --dry-run); plan_resume is what repairs and rewrites the file.
    """
    versions = installed_engine_versions(specs)
    rows = {row["id"]: row for row in read_rows(path)}
    finished = stale = 0
    for spec in specs:
        row = rows.get(spec.id)
        if row is None:
            continue
        if stale_field(row, spec, versions) is not None:
            stale += 1
        elif not (retry_errors and row.get("status") == ERROR_STATUS):
            finished += 1
    return finished, stale


def plan_resume(specs: Sequence, path: pathlib.Path, *, force: bool = False,
                retry_errors: bool = False, manifest: dict | None = None) -> ResumePlan:
    """Compare the file with `specs`: skip finished ids, refuse (or with `force` drop) stale ones.

    Rows whose id is not among `specs` (e.g. other hands of an earlier run) are kept.
    `manifest` (the folder's, if any) tells which rows are foreign.
    """
    rows = read_rows(path, repair=True)
    wanted = {spec.id: spec for spec in specs}
    versions = installed_engine_versions(specs)
    stale = [(row, stale_field(row, wanted[row["id"]], versions)) for row in rows
             if row["id"] in wanted]
    stale = [(row, why) for row, why in stale if why is not None]
    if stale and not force:
        row, (field, theirs, ours) = stale[0]
        raise ConfigError(_FLAG_OF_STALE[field], f"{field} {ours}", (
            f"{len(stale)} of the episodes in {path.parent} were run with another {field} "
            f"(e.g. {row['id']}: {field} {theirs!r} there); use another --out, or --force to "
            "rerun those episodes with this run's settings"))

    stale_ids = {row["id"] for row, _ in stale}

    def keep(row):
        if row["id"] in stale_ids:
            return False
        return not (retry_errors and row["id"] in wanted and row["status"] == ERROR_STATUS)

    kept, seen = [], set()
    for row in rows:
        if keep(row) and row["id"] not in seen:
            kept.append(row)
            seen.add(row["id"])
    if len(kept) != len(rows):
        write_rows_atomically(path, kept)
    todo = [spec for spec in specs if spec.id not in seen]
    foreign = foreign_rows(kept, manifest)
    return ResumePlan(todo, len(specs) - len(todo), len(rows) - len(kept), len(foreign),
                      foreign[0]["id"] if foreign else "")


def foreign_rows(rows: Sequence[dict], manifest: dict | None) -> list[dict]:
    """The rows no run of `manifest` wrote: a `run_id` the manifest does not list, or
    (rows older than run ids) a settings_hash no run of it made. All rows, without a
    manifest."""
    manifest = manifest if isinstance(manifest, dict) else {}
    runs = [run for run in manifest.get("runs") or [] if isinstance(run, dict)]
    run_ids = {run.get("id") for run in runs if isinstance(run.get("id"), str)}
    settings = set(manifest["settings"]) if isinstance(manifest.get("settings"), dict) else set()
    settings |= {run.get("settings_hash") for run in runs
                 if isinstance(run.get("settings_hash"), str)}
    legacy = manifest.get(LEGACY_KEY) if isinstance(manifest.get(LEGACY_KEY), dict) else manifest
    if isinstance(legacy.get("settings_hash"), str):
        settings.add(legacy["settings_hash"])

    def foreign(row: dict) -> bool:
        if row.get("run_id"):
            return row["run_id"] not in run_ids
        return row.get("settings_hash") not in settings

    return [row for row in rows if foreign(row)]


# -- the manifest -----------------------------------------------------------------------------
def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")


def new_run_id() -> str:
    """A run's id: its UTC start time and the driver's pid, e.g. 20261224T130501Z-12345."""
    return f"{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime())}-{os.getpid()}"


def read_manifest(path: pathlib.Path) -> dict | None:
    """manifest.json as a dict; None if it is absent or unreadable (not JSON, not an object,
    bad bytes, a folder). Never raises: the report does not need the manifest."""
    try:
        data = json.loads(pathlib.Path(path).read_bytes())
    except (OSError, ValueError, RecursionError):
        return None
    return data if isinstance(data, dict) else None


def load_manifest(path: pathlib.Path) -> dict | None:
    """manifest.json for a run to extend: None if absent; ResultsIOError (one line: move it
    away, the rows are safe) if it is not a coorgrasp-bench manifest."""
    path = pathlib.Path(path)
    fix = ("move it away (the rows in episodes.jsonl are safe; the next run starts a new "
           "manifest) or use another --out")
    with results_io(path):
        if not path.exists():
            return None
        _require_file_or_nothing(path)
        data = path.read_bytes()
    try:
        manifest = json.loads(data)
    except (ValueError, RecursionError):
        raise ResultsIOError(path, f"is not a JSON manifest: {fix}") from None
    if not isinstance(manifest, dict):
        raise ResultsIOError(path, f"is a JSON {type(manifest).__name__}, not a manifest: {fix}")
    if manifest.get("format") == PLAN_FORMAT:
        raise ResultsIOError(path, f"is a plan file (format {PLAN_FORMAT}), not a manifest: "
                             "--out is a plan folder; give another --out")
    if manifest.get("format") != FORMAT:
        raise ResultsIOError(path, f"has format {str(manifest.get('format'))[:40]!r}, not "
                             f"{FORMAT!r}: {fix}")
    runs = manifest.get("runs", [])
    if not isinstance(runs, list) or not all(isinstance(run, dict) for run in runs):
        raise ResultsIOError(path, f"its 'runs' is not a list of objects: {fix}")
    if not isinstance(manifest.get("settings", {}), dict):
        raise ResultsIOError(path, f"its 'settings' is not an object: {fix}")
    return manifest


def write_json_atomically(path: pathlib.Path, data: dict) -> None:
    """Replace `path` with `data` as JSON (coorgrasp_drake.atomic_files; no temp file left)."""
    text = json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n"
    with results_io(path):
        _require_file_or_nothing(path)
        write_text_atomically(path, text)


def upgrade_manifest(manifest: dict) -> dict:
    """A manifest in today's layout: the top-level keys that described only the latest
    run of an older manifest moved under LEGACY_KEY, its settings into `settings`."""
    legacy = {key: manifest.pop(key) for key in LEGACY_TOP_LEVEL if key in manifest}
    settings = manifest.setdefault("settings", {})
    if legacy:
        manifest[LEGACY_KEY] = legacy
        if isinstance(legacy.get("settings_hash"), str) and \
                isinstance(legacy.get("scenario_settings"), dict):
            settings.setdefault(legacy["settings_hash"], legacy["scenario_settings"])
    return manifest


def start_manifest(out: pathlib.Path, config, executor: dict, n_planned: int,
                   resume: ResumePlan, settings: dict, settings_digest: str) -> dict:
    """Write manifest.json with this run appended to `runs`; returns the run entry.

    `config` is the run's BenchConfig; `settings` the shared scenario settings and
    `settings_digest` their hash (recorded in the run and under `settings`).
    """
    path = out / MANIFEST_FILE
    manifest = upgrade_manifest(load_manifest(path) or {"format": FORMAT, "runs": []})
    run = {"id": new_run_id(), "start": _now(), "start_unix": time.time(), "end": None,
           "end_unix": None, "outcome": "running", "executor": executor,
           "config": config.to_json(), "settings_hash": settings_digest,
           "versions": software_versions(), "machine": machine_info(),
           "fp_env": fp_environment(), "episodes_planned": n_planned,
           "episodes_already_done": resume.done, "rows_dropped": resume.dropped,
           "foreign_rows": resume.foreign, "episodes_to_run": len(resume.todo),
           "episodes_run": 0, "statuses": {}, "command": sys.argv}
    manifest["format"] = FORMAT
    manifest["settings"][settings_digest] = settings
    manifest["hashes"] = HASHES
    manifest["latest_run"] = run["id"]
    manifest.setdefault("runs", []).append(run)
    write_json_atomically(path, manifest)
    return run


def finish_manifest(out: pathlib.Path, run: dict, outcome: str = "completed") -> None:
    """Record the end, outcome, episode counts and throughput of the run in manifest.json."""
    path = out / MANIFEST_FILE
    manifest = load_manifest(path) or {"format": FORMAT, "runs": [], "settings": {}}
    run["end"], run["end_unix"] = _now(), time.time()
    run["outcome"] = outcome
    elapsed = run["end_unix"] - run["start_unix"]
    cores = run["executor"].get("cores") or 1
    run["elapsed_s"] = elapsed
    run["episodes_per_core_minute"] = (run["episodes_run"] / (elapsed / 60 * cores)
                                       if elapsed > 0 else None)
    runs = manifest.setdefault("runs", [])
    index = next((i for i, old in enumerate(runs) if old.get("id") == run["id"]), None)
    if index is None:
        runs.append(run)
    else:
        runs[index] = run
    write_json_atomically(path, manifest)
