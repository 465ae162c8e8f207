"""The benchmark runner: every (engine, hand, method, grasp, offset, direction, noise) episode.

    from coorgrasp_drake.sims.benchmark import BenchConfig, run_benchmark
    run_benchmark(BenchConfig(hands=("shadow",), methods=("ours", "open_loop")), "results")

or `coorgrasp bench ...` (coorgrasp_drake/cli.py). `enumerate_episodes`
expands a `BenchConfig` into `EpisodeSpec`s: the first `max_grasps` grasps of
every hand (the dgn_subset, or a folder of coorgrasp JSON plans), every
method, every offset (0 gives direction 0 only; a nonzero offset the 8
directions 0..7 in the reference's order) and every noise scale. Each episode
has a stable id, `<engine>/<hand>/<method>/<grasp>/off<cm>/dir<i>/noise<x>`, a
seed derived from the base seed and that id, and a config hash of everything
else that affects its result (the shared scenario settings and the plan).

Episodes run in local worker processes (one per core by default; each hand is
assembled once per process) or as Ray tasks on an existing cluster. Each
finished episode is appended to RESULTS/episodes.jsonl (flush + fsync), so a
killed run resumes: a rerun skips the ids already in the file with the same
config hash, drops an unterminated last line, and refuses ids whose hash
differs (use another --out, or `force`). RESULTS/manifest.json records
versions, machine, config, seeds and the start and end of every run.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import os
import pathlib
import platform
import resource
import subprocess
import sys
import time
import traceback
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Sequence

from coorgrasp_drake.exceptions import ConfigError, CoorgraspError, InvalidInput

EPISODES_FILE = "episodes.jsonl"
MANIFEST_FILE = "manifest.json"
FORMAT = "coorgrasp-bench/1"
DEFAULT_HANDS = ("shadow", "allegro", "leap_tac3d")  # the dgn_subset's hands
DGN_SUBSET = "dgn_subset"
N_DIRECTIONS = 8
# Worker processes are replaced after this many episodes: pydrake leaks each episode's diagram
# (~1-3 MB; RobotLocomotion/drake#24529), so a long-lived worker would keep growing.
EPISODES_PER_WORKER = 100
# Replace a local worker once its peak resident memory passes this (MB): pydrake does not free
# an episode's diagram (~1-3.7 MB per Drake episode, 8.5 MB with the LEAP-Tac3D meshes).
WORKER_MEMORY_MB = 450.0
# ... but not before this many episodes: a worker's base (pydrake, MuJoCo, the hand models:
# 488 MB with the LEAP-Tac3D meshes) may itself exceed the budget, and a restart costs ~3 s.
MIN_EPISODES_PER_WORKER = 10
# Scenario fields that every episode sets itself (they are in the episode id, not the hash).
EPISODE_FIELDS = ("engine", "hand", "plan", "dgn_root", "method", "offset", "direction",
                  "noise", "seed")
_FLAG_OF_FIELD = {"engine": "--engine", "hand": "--hands", "plan": "--grasps",
                  "dgn_root": "--dgn-root", "method": "--methods", "offset": "--offsets",
                  "direction": "--offsets", "noise": "--noise", "seed": "--seed"}


# -- configuration ------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class BenchConfig:
    """What to run. Offsets in m, noise as the tactile noise scale (std = scale * |f|).

    `hands` None means the dgn_subset's three hands, or every hand the plans of
    a DIR name. `grasps` is 'dgn_subset' or a folder of coorgrasp JSON plans.
    `scenario_text` is YAML applied to the Defaults scenario of every episode.
    """

    hands: tuple[str, ...] | None = None
    methods: tuple[str, ...] = ("ours", "open_loop", "feedback", "no_arm", "independent_forces")
    grasps: str = DGN_SUBSET
    offsets: tuple[float, ...] = (0.0, 0.02)
    noise: tuple[float, ...] = (0.0,)
    engines: tuple[str, ...] = ("drake",)
    seed: int = 0
    max_grasps: int | None = None
    scenario_text: str = "{}"
    dgn_root: str = ""

    def to_json(self) -> dict:
        return dc.asdict(self)


def split_list(text: str, flag: str) -> tuple[str, ...]:
    """'a, b,,c' -> ('a', 'b', 'c'); ConfigError naming `flag` if nothing is left."""
    items = tuple(item.strip() for item in text.split(",") if item.strip())
    if not items:
        raise ConfigError(flag, text, "give a comma-separated list, e.g. a,b")
    return items


def parse_offsets(text: str) -> tuple[float, ...]:
    """'0,2cm' -> (0.0, 0.02): values in m, or with a unit suffix m, cm or mm.

    A bare number is metres; a bare number above 0.2 m is rejected as a likely
    unit slip (write 2cm, 20mm or 0.02).
    """
    values = []
    for item in split_list(text, "--offsets"):
        number, scale = item, 1.0
        for suffix, factor in (("mm", 1e-3), ("cm", 1e-2), ("m", 1.0)):
            if item.lower().endswith(suffix):
                number, scale = item[:-len(suffix)], factor
                break
        try:
            value = float(number) * scale
        except ValueError:
            raise ConfigError("--offsets", item, "use numbers in m or with a unit: "
                              "0,2cm or 0,0.02 or 0,20mm") from None
        if not math.isfinite(value) or value < 0:
            raise ConfigError("--offsets", item, "offsets are distances >= 0")
        if scale == 1.0 and not item.lower().endswith("m") and value > 0.2:
            raise ConfigError("--offsets", item, f"{value:g} m is not a plausible position "
                              f"error; write {item}cm or {value / 100:g} (m)")
        values.append(round(value, 9))
    return tuple(dict.fromkeys(values))


def parse_noise(text: str) -> tuple[float, ...]:
    """'0,0.1' -> (0.0, 0.1): tactile noise scales >= 0."""
    values = []
    for item in split_list(text, "--noise"):
        try:
            value = float(item)
        except ValueError:
            raise ConfigError("--noise", item, "use noise scales such as 0,0.1,0.2") from None
        if not math.isfinite(value) or value < 0:
            raise ConfigError("--noise", item, "noise scales are >= 0 (std = scale * |f|)")
        values.append(value)
    return tuple(dict.fromkeys(values))


def canonical_methods(names: Iterable[str]) -> tuple[str, ...]:
    """Registry names (aliases op/bs1/bs2/bs3 resolved), duplicates removed, order kept."""
    from coorgrasp_drake.controllers.registry import canonical_method
    from coorgrasp_drake.exceptions import UnknownName

    out = []
    for name in names:
        try:
            out.append(canonical_method(name))
        except UnknownName as error:
            raise ConfigError("--methods", name, str(error)) from None
    return tuple(dict.fromkeys(out))


def check_engines(engines: Iterable[str]) -> tuple[str, ...]:
    from coorgrasp_drake.sims.scenario import ENGINES

    engines = tuple(dict.fromkeys(engines))
    for engine in engines:
        if engine not in ENGINES:
            raise ConfigError("--engine", engine, f"choose from {', '.join(ENGINES)}")
    return engines


# -- scenario settings and hashing --------------------------------------------------------------
def base_scenario(scenario_text: str):
    """The Defaults scenario with `scenario_text` (YAML) applied; per-episode fields refused."""
    import yaml

    from coorgrasp_drake.sims.scenario import load_scenario

    try:
        overrides = yaml.safe_load(scenario_text) or {}
    except yaml.YAMLError as error:
        raise ConfigError("--scenario-text", scenario_text, f"not valid YAML ({error})") from None
    if not isinstance(overrides, dict):
        raise ConfigError("--scenario-text", scenario_text,
                          "give a YAML mapping, e.g. '{station: {contact_model: point}}'")
    for key in overrides:
        if key in EPISODE_FIELDS:
            raise ConfigError("--scenario-text", scenario_text,
                              f"'{key}' is set per episode; use {_FLAG_OF_FIELD[key]} instead")
    try:
        return load_scenario(data=scenario_text, defaults=load_scenario())
    except (CoorgraspError, RuntimeError) as error:  # bad keys, values or types
        raise ConfigError("--scenario-text", scenario_text, str(error)) from None


def scenario_settings(scenario) -> dict:
    """The scenario's shared settings (everything but the per-episode fields), JSON-ready."""
    settings = json.loads(json.dumps(dc.asdict(scenario), default=str))
    for key in EPISODE_FIELDS:
        settings.pop(key, None)
    return settings


def _digest(data) -> str:
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def plan_fingerprint(plan_json: dict) -> dict:
    """The plan's content without where its mesh folder lives (moving the data keeps hashes)."""
    plan = copy.deepcopy(plan_json)
    plan["object"] = {k: v for k, v in plan.get("object", {}).items() if k != "mesh_dir"}
    return plan


def settings_hash(settings: dict) -> str:
    """16 hex digits of sha256 over the shared settings alone (the same for every episode)."""
    return _digest(settings)[:16]


def config_hash(settings: dict, plan_json: dict) -> str:
    """16 hex digits of sha256 over the shared settings and the plan's content."""
    return _digest({"settings": settings, "plan": plan_fingerprint(plan_json)})[:16]


def episode_seed(base_seed: int, episode_id: str) -> int:
    """Deterministic 31-bit seed of one episode: sha256('<base>:<id>'), first 4 bytes."""
    digest = hashlib.sha256(f"{base_seed}:{episode_id}".encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def _number(value: float) -> str:
    """Compact, stable text of a number for ids: 2.0 -> '2', 0.1 -> '0.1'."""
    return f"{round(value, 6):g}"


def episode_id(engine: str, hand: str, method: str, grasp: str, offset: float, direction: int,
               noise: float) -> str:
    """`<engine>/<hand>/<method>/<grasp>/off<cm>/dir<i>/noise<x>` (offset in cm)."""
    return (f"{engine}/{hand}/{method}/{grasp}/off{_number(100 * offset)}/dir{direction}/"
            f"noise{_number(noise)}")


# -- episodes -----------------------------------------------------------------------------------
@dc.dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run; `task()` is the picklable dict a worker receives."""

    id: str
    config_hash: str
    settings_hash: str
    engine: str
    hand: str
    method: str
    grasp: str  # label in the id: dgn<index> or the plan file's stem
    offset: float  # m
    direction: int
    noise: float
    seed: int
    plan: dict  # coorgrasp JSON plan (plan_io.plan_to_json)
    scenario_text: str

    def task(self) -> dict:
        return dc.asdict(self)


def grasp_sets(config: BenchConfig) -> dict[str, list[tuple[str, dict]]]:
    """{hand: [(label, plan JSON), ...]}: the first `max_grasps` grasps of every hand."""
    from coorgrasp_drake.plan_io import load_plan, plan_to_json

    if config.grasps == DGN_SUBSET:
        from coorgrasp_drake.data_paths import dgn_root
        from coorgrasp_drake.sims.plans import dgn_grasps

        root = str(dgn_root(config.dgn_root).resolve())
        out = {}
        for hand in config.hands or DEFAULT_HANDS:
            try:
                grasps = dgn_grasps(hand, root)
            except InvalidInput as error:
                raise ConfigError("--hands", hand, str(error)) from None
            out[hand] = [(f"dgn{i:02d}", plan_to_json(g)) for i, g in enumerate(grasps)]
    else:
        folder = pathlib.Path(config.grasps).resolve()
        files = sorted(folder.glob("*.json")) if folder.is_dir() else []
        if not files:
            raise ConfigError("--grasps", config.grasps,
                              "give 'dgn_subset' or a folder holding coorgrasp JSON plans (*.json)")
        by_hand: dict[str, list[tuple[str, dict]]] = {}
        for path in files:
            grasp = load_plan(path)
            by_hand.setdefault(grasp.hand, []).append((path.stem, plan_to_json(grasp)))
        hands = config.hands or tuple(by_hand)
        for hand in hands:
            if hand not in by_hand:
                raise ConfigError("--hands", hand, f"{folder} has plans for "
                                  f"{', '.join(sorted(by_hand))} only")
        out = {hand: by_hand[hand] for hand in hands}
    if config.max_grasps is not None:
        out = {hand: grasps[:config.max_grasps] for hand, grasps in out.items()}
    return out


def normalized(config: BenchConfig) -> BenchConfig:
    """`config` with canonical method names, checked engines and an absolute plan folder."""
    grasps = config.grasps if config.grasps == DGN_SUBSET \
        else str(pathlib.Path(config.grasps).resolve())
    return dc.replace(config, methods=canonical_methods(config.methods),
                      engines=check_engines(config.engines), grasps=grasps)


def enumerate_episodes(config: BenchConfig) -> list[EpisodeSpec]:
    """Every episode of `config`, in a fixed order (see the module docstring)."""
    if config.max_grasps is not None and config.max_grasps < 1:
        raise ConfigError("--max-grasps", config.max_grasps, "take at least 1 grasp per hand")
    methods = canonical_methods(config.methods)
    engines = check_engines(config.engines)
    settings = scenario_settings(base_scenario(config.scenario_text))
    shared = settings_hash(settings)
    perturbations = [(offset, direction) for offset in config.offsets
                     for direction in range(N_DIRECTIONS if offset > 0 else 1)]
    specs = []
    for hand, grasps in grasp_sets(config).items():
        for label, plan in grasps:
            digest = config_hash(settings, plan)
            for engine, method, (offset, direction), noise in itertools.product(
                    engines, methods, perturbations, config.noise):
                eid = episode_id(engine, hand, method, label, offset, direction, noise)
                specs.append(EpisodeSpec(eid, digest, shared, engine, hand, method, label,
                                         offset, direction, noise, episode_seed(config.seed, eid),
                                         plan, config.scenario_text))
    ids = Counter(spec.id for spec in specs)
    duplicates = [eid for eid, n in ids.items() if n > 1]
    if duplicates:
        raise InvalidInput(f"episode ids are not unique (e.g. {duplicates[0]!r}): two plan "
                           "files of one hand share a name")
    return specs


# -- the worker side ----------------------------------------------------------------------------
_HANDS: dict[tuple[str, str], object] = {}  # (hand, sensing) -> AssembledHand or error text
_SCENARIOS: dict[str, object] = {}  # scenario_text -> base GraspScenario
_BLAS_LIMIT = []


def _worker_setup() -> None:
    """Once per process: one BLAS thread (see coorgrasp_drake/runtime.py)."""
    if not _BLAS_LIMIT:
        from coorgrasp_drake.runtime import single_threaded_blas

        _BLAS_LIMIT.append(single_threaded_blas())


def _assembled_hand(name: str, sensing: str):
    """The hand, assembled once per process; a failure is remembered and re-raised."""
    key = (name, sensing)
    if key not in _HANDS:
        from coorgrasp_drake.models import assemble_hand

        try:
            _HANDS[key] = assemble_hand(name, sensing=sensing)
        except Exception as error:  # noqa: BLE001 - every episode of the hand reports it
            _HANDS[key] = f"{type(error).__name__}: {error}"
    hand = _HANDS[key]
    if isinstance(hand, str):
        raise InvalidInput(f"hand {name!r} could not be assembled, so its episodes cannot run: "
                           f"{hand}")
    return hand


DATA_VARIABLES = ("COORGRASP_DGN_ROOT", "MENAGERIE_ROOT", "COORGRASP_CACHE_DIR")


def data_environment(config: BenchConfig) -> dict[str, str]:
    """Where this process finds the data (absolute), for workers that have no setting of their own.

    A worker on another Ray node, or started in another working directory,
    would otherwise not find the dgn_subset (hand models, objects) or Menagerie.
    """
    from coorgrasp_drake.data_paths import dgn_root

    env = {name: str(pathlib.Path(os.environ[name]).resolve()) for name in DATA_VARIABLES
           if os.environ.get(name)}
    with contextlib.suppress(InvalidInput):  # no dgn_subset here: a DIR's plans may not need it
        env["COORGRASP_DGN_ROOT"] = str(dgn_root(config.dgn_root).resolve())
    return env


def _apply_data_environment(env: dict[str, str]) -> None:
    """Set the data variables this worker lacks, where the path exists on this machine."""
    for name, value in env.items():
        if not os.environ.get(name) and pathlib.Path(value).exists():
            os.environ[name] = value


def _scenario(task: dict):
    """A fresh copy of the base scenario with the episode's own fields set."""
    text = task["scenario_text"]
    if text not in _SCENARIOS:
        _SCENARIOS[text] = base_scenario(text)
    scenario = copy.deepcopy(_SCENARIOS[text])
    for field in ("engine", "hand", "method", "offset", "direction", "noise", "seed"):
        setattr(scenario, field, task[field])
    return scenario.validate()


def _require_engine(engine: str) -> None:
    if engine == "mujoco":
        try:
            import coorgrasp_drake.sims.mujoco_harness  # noqa: F401
        except ImportError as error:
            raise InvalidInput(f"engine 'mujoco' needs coorgrasp_drake.sims.mujoco_harness, "
                               f"which cannot be imported ({error}); use --engine drake") from None


def _execute(task: dict):
    """run_episode for one task; raises on what happens before the episode runs."""
    from coorgrasp_drake.plan_io import plan_from_json
    from coorgrasp_drake.sims.episode import run_episode

    scenario = _scenario(task)
    grasp = plan_from_json(task["plan"], where=task["grasp"])
    _require_engine(scenario.engine)
    hand = _assembled_hand(scenario.hand, scenario.sensing)
    result = run_episode(scenario, grasp=grasp, hand=hand)
    if result.engine != scenario.engine:
        raise InvalidInput(f"run_episode ran engine {result.engine!r} for an {scenario.engine!r} "
                           "scenario; this version does not dispatch that engine")
    return result


def error_result(task: dict, message: str, wall_s: float = 0.0):
    """An EpisodeResult with status 'error' for an episode that could not run."""
    from coorgrasp_drake.sims.episode_result import EpisodeResult

    return EpisodeResult(
        name=task["plan"].get("name", task["grasp"]), hand=task["hand"], method=task["method"],
        engine=task["engine"], offset=task["offset"], direction=task["direction"],
        noise=task["noise"], seed=task["seed"], status="error", message=message, wall_s=wall_s)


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


def bench_row(task: dict, result, worker_s: float) -> dict:
    """The JSONL row: EpisodeResult.row() plus id, hash, grasp label, object and worker data."""
    row = {"id": task["id"], "config_hash": task["config_hash"],
           "settings_hash": task["settings_hash"], "grasp": task["grasp"],
           "object": task["plan"].get("object", {}).get("name", "")}
    row.update(result.row())
    row.update(
        worker_s=worker_s,
        peak_rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,  # Linux: KiB
        worker_pid=os.getpid(), worker_host=platform.node(), finished_unix=time.time())
    return json_safe(row)


def run_task(task: dict) -> dict:
    """Run one episode task and return its row; never raises (failures are status 'error')."""
    _worker_setup()
    _apply_data_environment(task.get("env", {}))
    start = time.perf_counter()
    try:
        result = _execute(task)
    except Exception as error:  # noqa: BLE001 - one episode never stops the run
        result = error_result(task, f"{type(error).__name__}: {error}\n"
                              f"{traceback.format_exc(limit=4)}", time.perf_counter() - start)
    return bench_row(task, result, time.perf_counter() - start)


def _worker_main(connection) -> None:
    """A local worker: receive tasks until None (or the parent is gone), send rows back."""
    _worker_setup()
    with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C reaches the whole process group
        while True:
            try:
                task = connection.recv()
            except (EOFError, OSError):
                return
            if task is None:
                return
            row = run_task(task)
            try:
                connection.send(row)
            except (BrokenPipeError, OSError):
                return


# -- executors ----------------------------------------------------------------------------------
def crash_row(task: dict, message: str) -> dict:
    """The row of an episode whose worker died (segfault, out of memory, lost Ray node)."""
    return bench_row(task, error_result(task, message), 0.0) | {
        "worker_pid": None, "worker_host": None, "peak_rss_mb": None}


class _LocalWorker:
    """One spawned worker process with its pipe and the task it is running."""

    def __init__(self, context):
        self.connection, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child,), daemon=True,
                                       name="coorgrasp-bench-worker")
        self.process.start()
        child.close()
        self.task: dict | None = None
        self.episodes = 0  # tasks submitted so far

    def submit(self, task: dict) -> None:
        self.task = task
        self.episodes += 1
        self.connection.send(task)

    def stop(self, timeout: float = 5.0) -> None:
        with contextlib.suppress(BrokenPipeError, OSError):
            self.connection.send(None)
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(timeout)
        self.connection.close()


def prepare_hands(hands: Sequence[str], env: dict) -> None:
    """Build the cached light robot of every hand not yet cached, in a short-lived process.

    The first assembly of a hand compiles its full MuJoCo model (270 MB more for
    LEAP-Tac3D's meshes); doing it here keeps every worker at the light model's
    memory. A hand that fails to assemble is left to the workers, whose episodes
    then report the error. With Ray this fills this machine's cache; the first
    worker on each other node builds its own.
    """
    from coorgrasp_drake.models.assembly import is_prepared

    todo = []
    with _temporary_environment(env):
        for hand in hands:
            try:
                if not is_prepared(hand):
                    todo.append(hand)
            except Exception:  # noqa: BLE001 - the workers report it per episode
                continue
    if todo:
        import multiprocessing

        process = multiprocessing.get_context("spawn").Process(
            target=_prepare_main, args=(todo, env), daemon=True)
        process.start()
        process.join()


@contextlib.contextmanager
def _temporary_environment(env: dict[str, str]):
    """`_apply_data_environment` for the duration of a block (this process keeps its own)."""
    saved = dict(os.environ)
    _apply_data_environment(env)
    try:
        yield
    finally:
        os.environ.clear()
        os.environ.update(saved)


def _prepare_main(hands: Sequence[str], env: dict) -> None:
    _apply_data_environment(env)
    from coorgrasp_drake.models import assemble_hand

    for hand in hands:
        with contextlib.suppress(Exception):
            assemble_hand(hand)


def run_local(tasks: Sequence[dict], workers: int,
              episodes_per_worker: int = EPISODES_PER_WORKER,
              worker_memory_mb: float = WORKER_MEMORY_MB) -> Iterator[dict]:
    """Rows of `tasks` as they finish, from `workers` spawned processes (one task at a time each).

    A worker that dies mid-episode gives that episode an 'error' row and is
    replaced; a worker is also replaced after `episodes_per_worker` episodes
    (0: never) or once its peak memory passes `worker_memory_mb` (0: never) after
    at least MIN_EPISODES_PER_WORKER episodes, since every pydrake episode
    diagram leaks a few MB.
    """
    import multiprocessing
    from multiprocessing.connection import wait

    context = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    pool = [_LocalWorker(context) for _ in range(min(workers, len(pending)))]
    try:
        for worker in pool:
            worker.submit(pending.popleft())
        while any(worker.task is not None for worker in pool):
            busy = [worker for worker in pool if worker.task is not None]
            wait([w.connection for w in busy] + [w.process.sentinel for w in busy])
            for index, worker in enumerate(pool):
                row = _collect(worker) if worker.task is not None else None
                if row is None:
                    continue
                yield row
                worker.task = None
                if not pending:
                    continue
                too_big = (worker_memory_mb and worker.episodes >= MIN_EPISODES_PER_WORKER
                           and (row.get("peak_rss_mb") or 0) > worker_memory_mb)
                if not worker.process.is_alive() or too_big or (
                        episodes_per_worker and worker.episodes >= episodes_per_worker):
                    worker.stop()
                    worker = pool[index] = _LocalWorker(context)
                worker.submit(pending.popleft())
    finally:
        for worker in pool:
            worker.stop()


def _collect(worker: _LocalWorker) -> dict | None:
    """The worker's row if it has one, a crash row if it died, else None (still running)."""
    if worker.connection.poll():
        try:
            return worker.connection.recv()
        except (EOFError, OSError):
            pass
    elif worker.process.is_alive():
        return None
    worker.process.join(1.0)
    code = worker.process.exitcode
    how = f"signal {-code}" if code is not None and code < 0 else f"exit code {code}"
    return crash_row(worker.task, f"the worker process died during the episode ({how}: "
                     "a crash in the simulator, or out of memory)")


def run_ray(tasks: Sequence[dict], address: str | None,
            episodes_per_worker: int = EPISODES_PER_WORKER) -> Iterator[dict]:
    """Rows of `tasks` as they finish, as Ray tasks (one CPU each) on the cluster at `address`.

    Uses the Ray session of this process if one is initialized, else
    `ray.init(address=address)`. A Ray worker process is replaced after
    `episodes_per_worker` tasks (0: never), as the local workers are. The data
    (dgn_subset, Menagerie) must be readable on every node; a worker that lacks
    COORGRASP_DGN_ROOT or MENAGERIE_ROOT gets the driver's paths if they exist there.
    """
    ray = _ray(address)
    remote = ray.remote(num_cpus=1, max_retries=0, max_calls=episodes_per_worker)(run_task)
    running = {remote.remote(task): task for task in tasks}
    while running:
        done, _ = ray.wait(list(running), num_returns=1)
        for ref in done:
            task = running.pop(ref)
            try:
                row = ray.get(ref)
            except Exception as error:  # noqa: BLE001 - a lost worker or node: the episode fails
                row = crash_row(task, f"the Ray task failed: {type(error).__name__}: {error}")
            yield row


# -- the results file ---------------------------------------------------------------------------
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

    todo: list[EpisodeSpec]
    done: int  # episodes of this config already in the file
    dropped: int  # rows removed (force, retry_errors)


def resume_counts(specs: Sequence[EpisodeSpec], path: pathlib.Path) -> tuple[int, int]:
    """(finished, stale): ids of `specs` in the file with the same and with another hash.

    Reads only (for --dry-run); plan_resume is what repairs and rewrites the file.
    """
    hashes = {row.get("id"): row.get("config_hash") for row in read_rows(path)}
    finished = sum(1 for spec in specs if hashes.get(spec.id) == spec.config_hash)
    stale = sum(1 for spec in specs if spec.id in hashes and hashes[spec.id] != spec.config_hash)
    return finished, stale


def plan_resume(specs: Sequence[EpisodeSpec], path: pathlib.Path, *, force: bool = False,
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


# -- the manifest -------------------------------------------------------------------------------
def _version(distribution: str) -> str | None:
    from importlib import metadata

    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


def _git_revision() -> dict:
    """The source tree's commit and whether it has uncommitted changes (None outside git)."""
    root = pathlib.Path(__file__).resolve().parents[1]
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


def start_manifest(out: pathlib.Path, config: BenchConfig, executor: dict, n_planned: int,
                   resume: ResumePlan) -> dict:
    """Write manifest.json with this run appended to `runs`; returns the run entry."""
    path = out / MANIFEST_FILE
    manifest = json.loads(path.read_text()) if path.is_file() else {"format": FORMAT, "runs": []}
    scenario = base_scenario(config.scenario_text)
    run = {"start": _now(), "start_unix": time.time(), "end": None, "end_unix": None,
           "executor": executor, "config": config.to_json(), "episodes_planned": n_planned,
           "episodes_already_done": resume.done, "rows_dropped": resume.dropped,
           "episodes_to_run": len(resume.todo), "episodes_run": 0, "statuses": {},
           "command": sys.argv}
    manifest.update(
        format=FORMAT, config=config.to_json(), scenario_settings=scenario_settings(scenario),
        seeds={"base": config.seed, "episode_seed": "int.from_bytes(sha256(f'{base}:{id}')"
               "[:4], 'little') & 0x7FFFFFFF"},
        settings_hash=settings_hash(scenario_settings(scenario)),
        config_hash="sha256 of {settings: scenario_settings, plan: plan without mesh_dir}[:16]",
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


# -- the run ------------------------------------------------------------------------------------
@dc.dataclass
class BenchSummary:
    """What a call of run_benchmark did."""

    out: pathlib.Path
    planned: int
    skipped: int
    ran: int
    statuses: dict
    elapsed_s: float


def _ray(address: str | None):
    """The ray module, connected: this process's session, or ray.init(address=address)."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--ray", address, "Ray is not installed: pip install "
                          "'coorgrasp-drake[cluster]' (or run without --ray)") from None
    if not ray.is_initialized():
        ray.init(address=address)
    return ray


def _ray_cores(address: str | None) -> int | None:
    """CPUs of the Ray cluster (the manifest's core count for throughput)."""
    return int(_ray(address).cluster_resources().get("CPU", 0)) or None


def run_benchmark(config: BenchConfig, out, *, workers: int | None = None,
                  ray_address: str | None = None, use_ray: bool = False, force: bool = False,
                  retry_errors: bool = False, progress: bool = True,
                  episodes_per_worker: int = EPISODES_PER_WORKER,
                  worker_memory_mb: float = WORKER_MEMORY_MB,
                  on_row: Callable[[dict], None] | None = None) -> BenchSummary:
    """Run every episode of `config` not yet in OUT/episodes.jsonl (see the module docstring).

    `workers` local processes (default: the usable CPUs), or Ray tasks when
    `use_ray` (address None: this process's Ray session or a new local one).
    """
    if workers is not None and workers < 1:
        raise ConfigError("--workers", workers, "use at least 1 worker process")
    if episodes_per_worker < 0:
        raise ConfigError("--episodes-per-worker", episodes_per_worker,
                          "use 0 (never replace a worker) or a positive count")
    out = pathlib.Path(out)
    config = normalized(config)
    specs = enumerate_episodes(config)
    out.mkdir(parents=True, exist_ok=True)
    resume = plan_resume(specs, out / EPISODES_FILE, force=force, retry_errors=retry_errors)
    if use_ray:
        executor = {"kind": "ray", "address": ray_address, "cores": _ray_cores(ray_address),
                    "episodes_per_worker": episodes_per_worker}
    else:
        usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") \
            else os.cpu_count()
        workers = workers or usable or 1
        executor = {"kind": "local", "workers": workers, "cores": min(workers, len(resume.todo))
                    or workers, "episodes_per_worker": episodes_per_worker,
                    "worker_memory_mb": worker_memory_mb}
    run = start_manifest(out, config, executor, len(specs), resume)
    env = data_environment(config)
    tasks = [spec.task() | {"env": env} for spec in resume.todo]
    prepare_hands(sorted({task["hand"] for task in tasks}), env)
    rows = run_ray(tasks, ray_address, episodes_per_worker) if use_ray \
        else run_local(tasks, workers, episodes_per_worker, worker_memory_mb)
    statuses: Counter = Counter()
    start = time.perf_counter()
    try:
        with (out / EPISODES_FILE).open("a") as handle, \
                _progress_bar(len(tasks), resume.done, progress) as bar:
            for row in rows:
                append_row(handle, row)
                statuses[row["status"]] += 1
                run["episodes_run"] += 1
                bar.update(1)
                bar.set_postfix(dict(sorted(statuses.items())), refresh=False)
                if on_row is not None:
                    on_row(row)
    finally:
        rows.close()  # stops the workers now, also on an exception or Ctrl-C
    run["statuses"] = dict(statuses)
    finish_manifest(out, run)
    return BenchSummary(out, len(specs), resume.done, len(tasks), dict(statuses),
                        time.perf_counter() - start)


def _progress_bar(total: int, done: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, desc=f"episodes ({done} done before)" if done else "episodes",
                unit="ep", smoothing=0.05, dynamic_ncols=True, disable=not enabled,
                file=sys.stderr)
