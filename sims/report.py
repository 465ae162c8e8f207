"""Tables and charts of a benchmark folder (`coorgrasp report RESULTS`).

Reads RESULTS/episodes.jsonl (and manifest.json) from `coorgrasp bench` and
writes RESULTS/report.md, report.csv (one line per engine x offset x noise x
hand x method), report.json (everything, including per-episode agreement) and
PNGs:

- Table II in the paper's layout, per engine, offset and noise: rows are the
  methods, columns per hand SR %, Pos mm, Rot deg and the normalized wrench as
  mean +- population std over successful episodes. SR = success / (success +
  failure + solver_degraded): a degraded episode counts as not successful even
  if its lift passed (that count is shown too); invalid_initialization and
  error episodes are left out of the rate and shown as counts.
- The 0 vs 2 cm comparison (paper Fig. 8): SR and Pos per method, averaged
  over hands, as a grouped bar chart.
- Table V (noise scale -> SR, Pos, Rot, Wrench, pooled over hands) when several
  noise levels were run.
- With the authors' per_episode.csv: their numbers on exactly the episodes we
  ran (matched on hand, method, grasp_id, offset, direction; their SR =
  success / (success + failure), invalid excluded) and how many episodes change
  outcome between our engine and their code.
- Throughput: wall time per episode (mean, median) per engine, hand and
  method, episodes per core-minute, and peak memory (ru_maxrss) per worker.
"""

from __future__ import annotations

import csv
import json
import pathlib
import statistics
from collections import Counter, defaultdict
from collections.abc import Iterable, Sequence

import numpy as np

from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.sims.benchmark import (
    DEFAULT_HANDS,
    EPISODES_FILE,
    MANIFEST_FILE,
    json_safe,
    read_rows,
)

METHOD_ORDER = ("open_loop", "feedback", "no_arm", "independent_forces", "ours")  # Table II
METHOD_LABELS = {"open_loop": "Open-loop", "feedback": "Feedback", "no_arm": "W/o arm",
                 "independent_forces": "Indep. forces", "ours": "Ours"}
REFERENCE_METHODS = {"ours": "ours", "op": "open_loop", "bs1": "feedback", "bs2": "no_arm",
                     "bs3": "independent_forces"}
METRICS = ("pos_err_mm", "rot_err_deg", "norm_wrench")
COUNTS = ("success", "failure", "solver_degraded", "invalid_initialization", "error")
PNG_DPI = 120


# -- loading ------------------------------------------------------------------------------------
def load_results(results: pathlib.Path) -> tuple[list[dict], dict]:
    """The rows (one per id, the last written wins) and the manifest ({} if absent)."""
    results = pathlib.Path(results)
    path = results / EPISODES_FILE
    if not path.is_file():
        raise InvalidInput(f"{path} not found: give the --out folder of a `coorgrasp bench` run")
    by_id = {row["id"]: row for row in read_rows(path)}
    if not by_id:
        raise InvalidInput(f"{path} holds no finished episode yet; run `coorgrasp bench` first")
    manifest_path = results / MANIFEST_FILE
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    return list(by_id.values()), manifest


def default_reference() -> pathlib.Path | None:
    """The authors' per_episode.csv beside the dgn_subset grasps, if it exists."""
    from coorgrasp_drake.data_paths import dgn_root

    try:
        path = dgn_root() / "reference_results" / "per_episode.csv"
    except InvalidInput:
        return None
    return path if path.is_file() else None


def _float(text: str) -> float | None:
    return float(text) if text not in ("", None) else None


def load_reference(path: pathlib.Path) -> list[dict]:
    """The authors' per_episode.csv as rows in our vocabulary (method names, offset in cm)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise InvalidInput(f"--reference {path} not found; give the authors' per_episode.csv "
                           "or --no-reference")
    rows = []
    with path.open(newline="") as handle:
        for line, record in enumerate(csv.DictReader(handle), start=2):
            try:
                rows.append({
                    "hand": record["hand"], "method": REFERENCE_METHODS[record["method"]],
                    "offset_cm": float(record["setting"].removeprefix("dist_")),
                    "direction": int(record["pos_idx"]), "name": record["grasp_id"],
                    "object": record["object_id"], "status": record["status"],
                    **{key: _float(record[key]) for key in METRICS},
                    "wall_s": _float(record["wall_s"]),
                    "solver_ms": _float(record["solver_ms_per_step"])})
            except (KeyError, ValueError) as error:
                raise InvalidInput(f"--reference {path}:{line}: not an authors' per_episode.csv "
                                   f"row ({type(error).__name__}: {error})") from None
    return rows


# -- statistics ---------------------------------------------------------------------------------
def offset_cm(row: dict) -> float:
    return round(100 * float(row["offset"]), 3)


def group_key(row: dict) -> tuple:
    """(engine, offset cm, noise, hand, method) of one of our rows."""
    return row["engine"], offset_cm(row), float(row["noise"]), row["hand"], row["method"]


def _mean_std(values: Sequence[float]) -> tuple[float | None, float | None]:
    """Mean and population std (as the reference's control_stat), None for no values."""
    if not values:
        return None, None
    array = np.asarray(values, dtype=float)
    return float(array.mean()), float(array.std())


def summarize(rows: Sequence[dict]) -> dict:
    """Counts per status, SR (degraded in the denominator) and metrics over successes."""
    counts = Counter(row["status"] for row in rows)
    successes = [row for row in rows if row["status"] == "success"]
    denominator = counts["success"] + counts["failure"] + counts["solver_degraded"]
    out = {"n": len(rows), **{status: counts[status] for status in COUNTS},
           "degraded_lifted": sum(1 for row in rows
                                  if row["status"] == "solver_degraded" and row.get("success")),
           "sr": 100.0 * counts["success"] / denominator if denominator else None}
    out |= _success_metrics(rows, successes)
    walls = [row["wall_s"] for row in rows if row.get("wall_s")]
    out["wall_s_median"] = statistics.median(walls) if walls else None
    busy = sum(row.get("worker_s") or row.get("wall_s") or 0.0 for row in rows)
    out["episodes_per_core_minute"] = 60.0 * len(rows) / busy if busy > 0 else None
    solver = [row["solver_ms_mean"] for row in rows if row.get("solver_ms_mean") is not None]
    out["solver_ms_mean"] = statistics.fmean(solver) if solver else None
    return out


def _success_metrics(rows: Sequence[dict], successes: Sequence[dict]) -> dict:
    """Mean and population std of each metric over the successes; mean wall time of all."""
    out = {}
    for key in METRICS:
        mean, std = _mean_std([row[key] for row in successes if row.get(key) is not None])
        out[f"{key}_mean"], out[f"{key}_std"] = mean, std
    walls = [row["wall_s"] for row in rows if row.get("wall_s")]
    out["wall_s_mean"] = statistics.fmean(walls) if walls else None
    return out


def summarize_reference(rows: Sequence[dict]) -> dict:
    """The authors' definitions: SR = success / (success + failure); invalid not simulated."""
    counts = Counter(row["status"] for row in rows)
    successes = [row for row in rows if row["status"] == "success"]
    denominator = counts["success"] + counts["failure"]
    out = {"n": len(rows), "success": counts["success"], "failure": counts["failure"],
           "invalid": counts["invalid"],
           "other": len(rows) - counts["success"] - counts["failure"] - counts["invalid"],
           "sr": 100.0 * counts["success"] / denominator if denominator else None}
    return out | _success_metrics(rows, successes)


def _ordered(values: Iterable[str], order: Sequence[str]) -> list[str]:
    values = set(values)
    return [v for v in order if v in values] + sorted(values - set(order))


def group_stats(rows: Sequence[dict]) -> dict[tuple, dict]:
    """{(engine, offset cm, noise, hand, method): summarize(...)} over our rows."""
    groups: dict[tuple, list] = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    return {key: summarize(members) for key, members in sorted(groups.items())}


def pooled_stats(rows: Sequence[dict], keys: Sequence[str]) -> dict[tuple, dict]:
    """summarize() of rows grouped by `keys` (e.g. pooled over hands for Table V)."""
    groups: dict[tuple, list] = defaultdict(list)
    for row in rows:
        groups[tuple(_field(row, key) for key in keys)].append(row)
    return {key: summarize(members) for key, members in sorted(groups.items())}


def _field(row: dict, key: str):
    return offset_cm(row) if key == "offset_cm" else row[key]


# -- the authors' results -----------------------------------------------------------------------
def episode_key(row: dict) -> tuple:
    """(hand, method, grasp_id, offset cm, direction): how our and their episodes match."""
    offset = row["offset_cm"] if "offset_cm" in row else offset_cm(row)
    return row["hand"], row["method"], row["name"], float(offset), int(row["direction"])


def outcome(status: str) -> str:
    """success, failure (degraded counts as failure, as in our SR), invalid or error."""
    return {"success": "success", "failure": "failure", "solver_degraded": "failure",
            "invalid_initialization": "invalid", "invalid": "invalid"}.get(status, "error")


def compare_reference(rows: Sequence[dict], reference: Sequence[dict]) -> dict:
    """Per engine: the authors' stats on our noise-0 episodes, and per-episode agreement."""
    theirs = {episode_key(row): row for row in reference}
    out = {}
    for engine in sorted({row["engine"] for row in rows}):
        pairs = [(row, theirs[episode_key(row)]) for row in rows
                 if row["engine"] == engine and float(row["noise"]) == 0.0
                 and episode_key(row) in theirs]
        if pairs:
            out[engine] = _agreement(pairs)
    return out


def _agreement(pairs: Sequence[tuple[dict, dict]]) -> dict:
    """Outcome changes and the authors' group stats for matched (ours, theirs) episodes."""
    groups: dict[tuple, list] = defaultdict(list)
    for ours, theirs in pairs:
        groups[(offset_cm(ours), ours["hand"], ours["method"])].append(theirs)
    confusion = Counter(f"{outcome(ours['status'])}->{outcome(theirs['status'])}"
                        for ours, theirs in pairs)
    changed = [(ours, theirs) for ours, theirs in pairs
               if outcome(ours["status"]) != outcome(theirs["status"])]
    by_group = Counter(f"{offset_cm(ours):g}cm/{ours['hand']}/{ours['method']}"
                       for ours, _ in changed)
    decisive = ("success", "failure")
    return {
        "matched": len(pairs), "changed": len(changed),
        "changed_valid_in_both": sum(1 for ours, theirs in changed
                                     if outcome(ours["status"]) in decisive
                                     and outcome(theirs["status"]) in decisive),
        "confusion": dict(sorted(confusion.items())),
        "changed_by_group": dict(sorted(by_group.items())),
        "changed_episodes": [{"id": ours["id"], "ours": ours["status"],
                              "theirs": theirs["status"]} for ours, theirs in changed],
        "groups": {key: summarize_reference(members) for key, members in sorted(groups.items())},
    }


# -- formatting ---------------------------------------------------------------------------------
def _cell(mean, std, digits: int) -> str:
    if mean is None:
        return "–"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def _sr(stats: dict | None) -> str:
    if stats is None or stats["sr"] is None:
        return "–"
    valid = stats["success"] + stats.get("failure", 0) + stats.get("solver_degraded", 0)
    return f"{stats['sr']:.1f} ({stats['success']}/{valid})"


def _metric_cells(stats: dict | None) -> list[str]:
    if stats is None:
        return ["–"] * 3
    return [_cell(stats["pos_err_mm_mean"], stats["pos_err_mm_std"], 1),
            _cell(stats["rot_err_deg_mean"], stats["rot_err_deg_std"], 1),
            _cell(stats["norm_wrench_mean"], stats["norm_wrench_std"], 2)]


def _counts_cell(stats: dict | None) -> str:
    if stats is None:
        return "–"
    degraded = f"{stats['solver_degraded']}"
    if stats["solver_degraded"]:
        degraded += f" ({stats['degraded_lifted']} lifted)"
    return (f"{stats['success']}/{stats['failure']}/{degraded}/"
            f"{stats['invalid_initialization']}/{stats['error']}")


def _table(header: Sequence[str], lines: Iterable[Sequence[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in line) + " |" for line in lines]
    return out


def _settings(stats: dict[tuple, dict]) -> list[tuple]:
    """The (engine, offset cm, noise) combinations present."""
    return sorted({key[:3] for key in stats})


def _hands(keys: Iterable[tuple]) -> list[str]:
    return _ordered({key[3] for key in keys}, DEFAULT_HANDS)


def _methods(keys: Iterable[tuple]) -> list[str]:
    return _ordered({key[4] for key in keys}, METHOD_ORDER)


def table_ii(stats: dict[tuple, dict], engine: str, offset: float, noise: float) -> list[str]:
    """Markdown Table II (and its counts table) for one engine, offset and noise."""
    keys = [key for key in stats if key[:3] == (engine, offset, noise)]
    hands, methods = _hands(keys), _methods(keys)
    header = ["Method"] + [f"{h} {c}" for h in hands
                           for c in ("SR %", "Pos mm", "Rot °", "Wrench")]
    lines, counts = [], []
    for method in methods:
        cells, count_cells = [METHOD_LABELS.get(method, method)], [METHOD_LABELS.get(method,
                                                                                   method)]
        for hand in hands:
            group = stats.get((engine, offset, noise, hand, method))
            cells += [_sr(group)] + _metric_cells(group)
            count_cells.append(_counts_cell(group))
        lines.append(cells)
        counts.append(count_cells)
    out = [f"### Table II: {engine}, offset {offset:g} cm, noise {noise:g}", ""]
    out += _table(header, lines)
    out += ["", "Episodes per outcome (success/failure/solver_degraded/invalid_initialization/"
            "error):", ""]
    out += _table(["Method"] + hands, counts)
    return out + [""]


def table_v(rows: Sequence[dict]) -> list[str]:
    """Markdown Table V (noise scale -> SR, Pos, Rot, Wrench, pooled over hands), or []."""
    pooled = pooled_stats(rows, ("engine", "offset_cm", "method", "noise"))
    out = []
    for engine, offset in sorted({key[:2] for key in pooled}):
        keys = [key for key in pooled if key[:2] == (engine, offset)]
        if len({key[3] for key in keys}) < 2:
            continue
        lines = []
        for method in _ordered({key[2] for key in keys}, METHOD_ORDER):
            for noise in sorted({key[3] for key in keys if key[2] == method}):
                group = pooled[(engine, offset, method, noise)]
                lines.append([METHOD_LABELS.get(method, method), f"{noise:g}", group["n"],
                              _sr(group)] + _metric_cells(group))
        out += [f"### Table V: tactile noise, {engine}, offset {offset:g} cm (all hands pooled)",
                ""]
        out += _table(["Method", "Noise scale", "n", "SR %", "Pos mm", "Rot °", "Wrench"], lines)
        out.append("")
    return out


def reference_tables(stats: dict[tuple, dict], comparison: dict, source) -> list[str]:
    """Markdown: ours vs the authors' on the same episodes, and the agreement counts."""
    out = ["## The authors' results on the same episodes", "",
           f"Source: `{source}`. Matched on hand, method, grasp_id, offset and direction, our "
           "noise-0 episodes only. Their SR = success / (success + failure): their 'invalid' "
           "episodes (initial penetration > 5 mm or a contact force > 1 N: not simulated) are "
           "excluded, as are ours (invalid_initialization); our SR also counts solver_degraded "
           "episodes as not successful. Pos, Rot and Wrench: mean ± std over successes.", ""]
    if not comparison:
        return out + ["No episode in common with the reference (it covers the dgn_subset grasps "
                      "of shadow, allegro and leap_tac3d at 0 and 2 cm, noise 0).", ""]
    for engine, data in comparison.items():
        lines = []
        for offset, hand, method in _paper_order(data["groups"]):
            theirs = data["groups"][(offset, hand, method)]
            ours = stats.get((engine, offset, 0.0, hand, method))
            our_cells, their_cells = _metric_cells(ours), _metric_cells(theirs)
            lines.append([f"{offset:g}", hand, METHOD_LABELS.get(method, method), theirs["n"],
                          _sr(ours), _sr_reference(theirs),
                          our_cells[0], their_cells[0], our_cells[1], their_cells[1],
                          our_cells[2], their_cells[2],
                          f"{ours['invalid_initialization']}/{ours['solver_degraded']}/"
                          f"{ours['error']}" if ours else "–", theirs["invalid"],
                          f"{_fmt(ours and ours['wall_s_mean'])} / "
                          f"{_fmt(theirs['wall_s_mean'])}"])
        out += [f"### {engine} vs the authors' code", ""]
        out += _table(["Offset cm", "Hand", "Method", "n", "SR % ours", "SR % authors",
                       "Pos ours", "Pos authors", "Rot ours", "Rot authors", "Wrench ours",
                       "Wrench authors", "ours inv/deg/err", "authors invalid",
                       "wall s ours / authors"], lines)
        out += ["", f"Per-episode agreement: {data['matched']} episodes matched, "
                f"**{data['changed']} change outcome** ({data['changed_valid_in_both']} of them "
                "valid in both, i.e. success <-> failure). Outcomes ours->authors (degraded "
                "counted as failure): " + ", ".join(f"{k} {n}" for k, n in
                                                     data["confusion"].items()) + ".", ""]
        if data["changed_by_group"]:
            out += _table(["Offset/hand/method", "changed"],
                          sorted(data["changed_by_group"].items()))
            out.append("")
        if data["changed_episodes"]:
            shown = data["changed_episodes"][:30]
            out += [f"Changed episodes (first {len(shown)}; all in report.json):", ""]
            out += [f"- `{c['id']}`: ours {c['ours']}, authors {c['theirs']}" for c in shown]
            out.append("")
    return out


def _paper_order(keys: Iterable[tuple]) -> list[tuple]:
    """(offset, hand, method) keys by offset, then hand and method in the paper's order."""
    hands = _ordered({k[1] for k in keys}, DEFAULT_HANDS)
    methods = _ordered({k[2] for k in keys}, METHOD_ORDER)
    return sorted(keys, key=lambda k: (k[0], hands.index(k[1]), methods.index(k[2])))


def _sr_reference(stats: dict) -> str:
    if stats["sr"] is None:
        return "–"
    return f"{stats['sr']:.1f} ({stats['success']}/{stats['success'] + stats['failure']})"


def error_table(rows: Sequence[dict]) -> list[str]:
    """Distinct error messages (first line) per engine and hand, with counts."""
    errors = Counter((row["engine"], row["hand"], (row.get("message") or "").splitlines()[0]
                      if row.get("message") else "")
                     for row in rows if row["status"] == "error")
    if not errors:
        return []
    out = ["## Errors", ""]
    out += _table(["Engine", "Hand", "Episodes", "Message"],
                  [[e, h, n, f"`{m[:300]}`"] for (e, h, m), n in sorted(errors.items())])
    return out + [""]


# -- throughput ---------------------------------------------------------------------------------
def throughput(rows: Sequence[dict], manifest: dict) -> dict:
    """Wall time per group, peak memory per worker, and each run's episodes per core-minute."""
    groups = pooled_stats(rows, ("engine", "hand", "method"))
    hands = _ordered({key[1] for key in groups}, DEFAULT_HANDS)
    methods = _ordered({key[2] for key in groups}, METHOD_ORDER)
    order = sorted(groups, key=lambda k: (k[0], hands.index(k[1]), methods.index(k[2])))
    per_group = [{"engine": e, "hand": h, "method": m, "n": groups[(e, h, m)]["n"],
                  **{key: groups[(e, h, m)][key] for key in
                     ("wall_s_mean", "wall_s_median", "episodes_per_core_minute",
                      "solver_ms_mean")}} for e, h, m in order]
    workers: dict[tuple, list] = defaultdict(list)
    for row in rows:
        if row.get("worker_pid") is not None:
            workers[(row.get("worker_host"), row["worker_pid"])].append(row)
    per_worker = [{"host": host, "pid": pid, "episodes": len(members),
                   "peak_rss_mb": max(r.get("peak_rss_mb") or 0.0 for r in members)}
                  for (host, pid), members in sorted(workers.items(), key=lambda kv: str(kv[0]))]
    runs = [{key: run.get(key) for key in ("start", "end", "elapsed_s", "episodes_run",
                                           "episodes_per_core_minute", "executor")}
            for run in manifest.get("runs", [])]
    peaks = [w["peak_rss_mb"] for w in per_worker]
    return {"groups": per_group, "workers": per_worker, "runs": runs,
            "peak_rss_mb_max": max(peaks) if peaks else None,
            "peak_rss_mb_median": statistics.median(peaks) if peaks else None}


def _fmt(value, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def throughput_tables(data: dict) -> list[str]:
    out = ["## Throughput", "",
           "Wall time per episode = run_episode's build + simulation (s), over every episode "
           "that ran (invalid_initialization ones stop after the start check). Episodes per "
           "core-minute = 60 x episodes / the worker time they took (each episode holds one "
           "core); the run lines divide by wall-clock time x cores instead, so they include "
           "process start-up and idle cores.", ""]
    out += _table(["Engine", "Hand", "Method", "n", "wall s mean", "wall s median",
                   "episodes / core-min", "solver ms / tick"],
                  [[g["engine"], g["hand"], METHOD_LABELS.get(g["method"], g["method"]), g["n"],
                    _fmt(g["wall_s_mean"]), _fmt(g["wall_s_median"]),
                    _fmt(g["episodes_per_core_minute"], 1), _fmt(g["solver_ms_mean"])]
                   for g in data["groups"]])
    out += ["", "Peak memory (ru_maxrss) per worker process: max "
            f"{_fmt(data['peak_rss_mb_max'], 0)} MB, median "
            f"{_fmt(data['peak_rss_mb_median'], 0)} MB over "
            f"{len(data['workers'])} workers.", ""]
    out += _table(["Host", "PID", "Episodes", "Peak RSS MB"],
                  [[w["host"], w["pid"], w["episodes"], _fmt(w["peak_rss_mb"], 0)]
                   for w in data["workers"]])
    if data["runs"]:
        out += ["", "Runs (manifest.json):", ""]
        out += _table(["Start", "End", "Executor", "Cores", "Episodes run", "Elapsed s",
                       "episodes / core-min"],
                      [[r["start"], r["end"] or "(killed)", (r["executor"] or {}).get("kind"),
                        (r["executor"] or {}).get("cores"), r["episodes_run"],
                        _fmt(r["elapsed_s"], 1), _fmt(r["episodes_per_core_minute"], 1)]
                       for r in data["runs"]])
    return out + [""]


# -- charts -------------------------------------------------------------------------------------
def _figure(rows: int, columns: int, size):
    from matplotlib.figure import Figure

    figure = Figure(figsize=size, layout="constrained")
    return figure, figure.subplots(rows, columns, squeeze=False)


def hand_average(stats: dict[tuple, dict], engine: str, offset: float, noise: float,
                 method: str, field: str) -> float | None:
    """Mean over hands of one field (e.g. 'sr', 'pos_err_mm_mean'), skipping hands without it."""
    values = [s[field] for (e, o, n, _, m), s in stats.items()
              if (e, o, n, m) == (engine, offset, noise, method) and s[field] is not None]
    return float(np.mean(values)) if values else None


def plot_offsets(stats: dict[tuple, dict], engine: str, path: pathlib.Path) -> pathlib.Path:
    """Fig. 8: SR and Pos per method, one bar per offset, averaged over hands (lowest noise)."""
    keys = [key for key in stats if key[0] == engine]
    noise = min(key[2] for key in keys)
    offsets = sorted({key[1] for key in keys if key[2] == noise})
    methods = _methods([key for key in keys if key[2] == noise])
    figure, axes = _figure(1, 2, (max(6.0, 1.6 * len(methods) * 2), 3.6))
    width = 0.8 / len(offsets)
    x = np.arange(len(methods))
    for axis, field, label in ((axes[0, 0], "sr", "success rate (%)"),
                               (axes[0, 1], "pos_err_mm_mean", "position error (mm)")):
        for i, offset in enumerate(offsets):
            values = [hand_average(stats, engine, offset, noise, m, field) for m in methods]
            axis.bar(x + (i - (len(offsets) - 1) / 2) * width,
                     [np.nan if v is None else v for v in values], width,
                     label=f"{offset:g} cm")
        axis.set_xticks(x, [METHOD_LABELS.get(m, m) for m in methods], rotation=20)
        axis.set_ylabel(label)
        axis.grid(axis="y", alpha=0.3)
    axes[0, 0].set_ylim(0, 105)
    axes[0, 0].legend(title="object offset")
    figure.suptitle(f"{engine}: object position error 0 vs 2 cm (mean over hands, "
                    f"noise {noise:g})")
    figure.savefig(path, dpi=PNG_DPI)
    return path


def plot_noise(rows: Sequence[dict], engine: str, path: pathlib.Path) -> pathlib.Path | None:
    """SR and Pos against the noise scale per method (offset 0 if present), or None."""
    pooled = pooled_stats([r for r in rows if r["engine"] == engine],
                          ("offset_cm", "method", "noise"))
    offset = min(key[0] for key in pooled)
    keys = [key for key in pooled if key[0] == offset]
    if len({key[2] for key in keys}) < 2:
        return None
    figure, axes = _figure(1, 2, (9.0, 3.6))
    for method in _ordered({key[1] for key in keys}, METHOD_ORDER):
        levels = sorted(key[2] for key in keys if key[1] == method)
        for axis, field in ((axes[0, 0], "sr"), (axes[0, 1], "pos_err_mm_mean")):
            values = [pooled[(offset, method, n)][field] for n in levels]
            axis.plot(levels, [np.nan if v is None else v for v in values], "o-",
                      label=METHOD_LABELS.get(method, method))
    axes[0, 0].set_ylabel("success rate (%)")
    axes[0, 0].set_ylim(0, 105)
    axes[0, 1].set_ylabel("position error (mm)")
    for axis in axes[0]:
        axis.set_xlabel("tactile noise scale")
        axis.grid(alpha=0.3)
    axes[0, 0].legend()
    figure.suptitle(f"{engine}: tactile noise (offset {offset:g} cm, all hands)")
    figure.savefig(path, dpi=PNG_DPI)
    return path


def plot_wall_times(data: dict, path: pathlib.Path) -> pathlib.Path:
    """Mean wall time per episode, per (engine, hand) group of bars over methods."""
    groups = data["groups"]
    labels = sorted({(g["engine"], g["hand"]) for g in groups})
    methods = _ordered({g["method"] for g in groups}, METHOD_ORDER)
    figure, axes = _figure(1, 1, (max(6.0, 1.5 * len(labels) + 3), 3.6))
    axis = axes[0, 0]
    width = 0.8 / len(methods)
    x = np.arange(len(labels))
    lookup = {(g["engine"], g["hand"], g["method"]): g["wall_s_mean"] for g in groups}
    for i, method in enumerate(methods):
        values = [lookup.get((e, h, method)) for e, h in labels]
        axis.bar(x + (i - (len(methods) - 1) / 2) * width,
                 [np.nan if v is None else v for v in values], width,
                 label=METHOD_LABELS.get(method, method))
    axis.set_xticks(x, [f"{e}\n{h}" for e, h in labels])
    axis.set_ylabel("wall s / episode (mean)")
    axis.grid(axis="y", alpha=0.3)
    axis.legend(fontsize="small")
    figure.savefig(path, dpi=PNG_DPI)
    return path


# -- files --------------------------------------------------------------------------------------
CSV_FIELDS = (["engine", "offset_cm", "noise", "hand", "method", "n", *COUNTS, "degraded_lifted",
               "sr"] + [f"{k}_{s}" for k in METRICS for s in ("mean", "std")]
              + ["wall_s_mean", "wall_s_median", "episodes_per_core_minute", "solver_ms_mean",
                 "ref_n", "ref_success", "ref_failure", "ref_invalid", "ref_sr"]
              + [f"ref_{k}_{s}" for k in METRICS for s in ("mean", "std")]
              + ["ref_wall_s_mean"])


def csv_lines(stats: dict[tuple, dict], comparison: dict) -> list[dict]:
    """One line per group; the ref_ columns hold the authors' stats on the same episodes."""
    lines = []
    for key, group in stats.items():
        engine, offset, noise, hand, method = key
        line = {"engine": engine, "offset_cm": offset, "noise": noise, "hand": hand,
                "method": method, **{k: group[k] for k in CSV_FIELDS if k in group}}
        theirs = comparison.get(engine, {}).get("groups", {}).get((offset, hand, method)) \
            if noise == 0.0 else None
        if theirs:
            line.update({f"ref_{k}": v for k, v in theirs.items() if f"ref_{k}" in CSV_FIELDS})
        lines.append(line)
    return lines


def _header(rows: Sequence[dict], manifest: dict, results: pathlib.Path) -> list[str]:
    statuses = Counter(row["status"] for row in rows)
    versions = manifest.get("versions", {})
    machine = manifest.get("machine", {})
    out = [f"# Benchmark report: `{results}`", "",
           f"{len(rows)} episodes: " + ", ".join(f"{n} {s}" for s, n in sorted(statuses.items()))
           + "."]
    if versions:
        git = versions.get("git") or {}
        out += ["", f"coorgrasp-drake {versions.get('coorgrasp-drake')} (git "
                f"{(git.get('commit') or '?')[:10]}{', modified' if git.get('dirty') else ''}), "
                f"drake {versions.get('drake')}, mujoco {versions.get('mujoco')}, "
                f"numpy {versions.get('numpy')}, Python {versions.get('python')}; "
                f"{machine.get('platform')}, {machine.get('cpu_count')} CPUs."]
    if manifest.get("config"):
        out += ["", f"Config: `{json.dumps(manifest['config'])}`"]
    settings = Counter(row.get("settings_hash") for row in rows)
    if len(settings) > 1:
        out += ["", f"**Warning: the rows come from {len(settings)} different scenario settings** "
                f"(settings_hash: {', '.join(f'{h} x {n}' for h, n in settings.most_common())}); "
                "the tables mix them. Rerun into a fresh --out to compare like with like."]
    out += ["", "SR = success / (success + failure + solver_degraded), in %, with (successes/"
            "denominator); invalid_initialization and error episodes are not in the rate and are "
            "counted below each table. Pos (mm), Rot (deg) and the normalized wrench: mean ± "
            "population std over successful episodes.", ""]
    return out


def write_report(results, *, reference=None) -> list[pathlib.Path]:
    """Write report.md, report.csv, report.json and the PNGs into `results`; returns the paths."""
    results = pathlib.Path(results)
    rows, manifest = load_results(results)
    stats = group_stats(rows)
    reference_rows = load_reference(reference) if reference is not None else None
    comparison = compare_reference(rows, reference_rows) if reference_rows else {}
    speed = throughput(rows, manifest)

    markdown = _header(rows, manifest, results) + ["## Table II", ""]
    for engine, offset, noise in _settings(stats):
        markdown += table_ii(stats, engine, offset, noise)
    noise_lines = table_v(rows)
    if noise_lines:
        markdown += ["## Table V: tactile noise", ""] + noise_lines
    paths = []
    markdown += ["## Position error 0 vs 2 cm (Fig. 8)", ""]
    offsets = sorted({key[1] for key in stats})
    if len(offsets) < 2:
        markdown += [f"Only offset {offsets[0]:g} cm was run; run --offsets 0,2cm to compare.",
                     ""]
    for engine in sorted({row["engine"] for row in rows}):
        path = plot_offsets(stats, engine, results / f"fig8_offsets_{engine}.png")
        markdown += [f"![{engine}]({path.name})", ""]
        paths.append(path)
        noise_path = plot_noise(rows, engine, results / f"noise_{engine}.png")
        if noise_path is not None:
            markdown += [f"![{engine} noise]({noise_path.name})", ""]
            paths.append(noise_path)
    if reference_rows is not None:
        markdown += reference_tables(stats, comparison, reference)
    markdown += error_table(rows)
    markdown += throughput_tables(speed)
    wall_path = plot_wall_times(speed, results / "wall_time.png")
    markdown += [f"![wall time]({wall_path.name})", ""]
    paths.append(wall_path)

    md_path, csv_path, json_path = (results / f"report.{ext}" for ext in ("md", "csv", "json"))
    md_path.write_text("\n".join(markdown))
    with csv_path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(csv_lines(stats, comparison))
    json_path.write_text(json.dumps(json_safe({
        "results": str(results), "episodes": len(rows),
        "statuses": dict(Counter(row["status"] for row in rows)),
        "groups": [{"engine": k[0], "offset_cm": k[1], "noise": k[2], "hand": k[3],
                    "method": k[4], **v} for k, v in stats.items()],
        "reference": None if reference_rows is None else {
            "path": str(reference),
            "engines": {engine: {**{k: v for k, v in data.items() if k != "groups"},
                                 "groups": [{"offset_cm": k[0], "hand": k[1], "method": k[2], **v}
                                            for k, v in data["groups"].items()]}
                        for engine, data in comparison.items()}},
        "throughput": speed,
    }), indent=1, allow_nan=False))
    return [md_path, csv_path, json_path, *paths]
