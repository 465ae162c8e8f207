"""Bootstrap intervals and the paper's findings, checked on a benchmark's rows.

Intervals: percentile bootstrap (2000 resamples, seeded, so a report is reproducible) of
the SR over valid episodes and of the mean Pos, Rot and wrench over successes, per
(engine, offset cm, noise, hand, method). The resampled unit is the grasp, (hand, grasp)
of each row: the episodes of one grasp (its directions, offsets and methods) share its
object and contacts and are not independent, so resampling episodes would narrow the
intervals as if each grasp were eight. A resample draws grasps with replacement and
takes the SR and the means over all their episodes (a ratio of sums).

Findings (paper, Sec. VI-B): at a nonzero offset ours has the lowest position error
(ours < no_arm < open loop) and the lowest wrench, with intervals that separate from
open loop's, and ours' SR is at least open loop's (where no_arm did not run, the
position order is ours < open loop). Each is reported per engine, offset, noise and
hand as holds / does not hold.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from coorgrasp_drake.controllers.registry import LABELS
from coorgrasp_drake.sims.episode_result import DEGRADED, FAILURE, SUCCESS
from coorgrasp_drake.sims.report.stats import METRICS, group_key
from coorgrasp_drake.sims.report.tables import hand_order, markdown_table, method_order

RESAMPLES = 2000
LEVEL = 0.95
SEED = 0


def bootstrap_clusters(clusters: Sequence[Sequence[float]], resamples: int = RESAMPLES,
                       level: float = LEVEL, seed: int = SEED) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean of all values, resampling whole clusters.

    Each resample draws len(clusters) clusters with replacement and takes the mean of
    all their values (sum over count); None values are left out, and so are clusters
    left empty. None when fewer than 2 clusters hold a value: one grasp gives no
    interval over grasps.
    """
    sums, counts = [], []
    for cluster in clusters:
        values = [float(v) for v in cluster if v is not None and np.isfinite(v)]
        if values:
            sums.append(sum(values))
            counts.append(len(values))
    if len(sums) < 2:
        return None
    sums, counts = np.asarray(sums), np.asarray(counts, dtype=float)
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(sums), size=(resamples, len(sums)))
    means = sums[picks].sum(axis=1) / counts[picks].sum(axis=1)
    tail = 50.0 * (1.0 - level)
    low, high = np.percentile(means, [tail, 100.0 - tail])
    return float(low), float(high)


def bootstrap_mean(values: Sequence[float], resamples: int = RESAMPLES, level: float = LEVEL,
                   seed: int = SEED) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the mean of independent `values` (None for fewer
    than 2): each value its own cluster."""
    return bootstrap_clusters([[v] for v in values], resamples, level, seed)


def grasp_key(row: dict) -> tuple:
    """The resampled unit of a row: (hand, grasp)."""
    return row["hand"], row.get("grasp") or row.get("name") or row["id"]


def grasp_intervals(rows: Sequence[dict]) -> dict:
    """{'sr': (lo, hi) in %, 'pos_err_mm': (lo, hi), ...} of `rows` (one group, or a pooled
    one: its grasps are those of all its hands), grasps resampled; None where too few."""
    by_grasp: dict[tuple, list] = defaultdict(list)
    for row in rows:
        by_grasp[grasp_key(row)].append(row)
    clusters = [by_grasp[key] for key in sorted(by_grasp, key=str)]
    valid = (SUCCESS, FAILURE, DEGRADED)
    out = {"sr": bootstrap_clusters([[100.0 * (row["status"] == SUCCESS) for row in cluster
                                      if row["status"] in valid] for cluster in clusters])}
    for metric in METRICS:
        out[metric] = bootstrap_clusters([[row.get(metric) for row in cluster
                                           if row["status"] == SUCCESS] for cluster in clusters])
    return out


def group_intervals(rows: Sequence[dict]) -> dict[tuple, dict]:
    """{group key: {'sr': (lo, hi) in %, 'pos_err_mm': (lo, hi), ...}} (None: too few),
    grasps resampled."""
    groups: dict[tuple, list] = defaultdict(list)
    for row in rows:
        groups[group_key(row)].append(row)
    return {key: grasp_intervals(members) for key, members in sorted(groups.items())}


def _interval(bounds, digits: int) -> str:
    return "–" if bounds is None else f"[{bounds[0]:.{digits}f}, {bounds[1]:.{digits}f}]"


def interval_table(stats: dict[tuple, dict], intervals: dict[tuple, dict], engine: str,
                   offset: float, noise: float) -> list[str]:
    """Markdown: per method and hand, each quantity's mean with its 95 % interval."""
    keys = [key for key in stats if key[:3] == (engine, offset, noise)]
    hands, methods = hand_order(keys), method_order(keys)
    header = ["Method"] + [f"{h} {c}" for h in hands for c in ("SR %", "Pos mm", "Rot °",
                                                                "Wrench")]
    lines = []
    for method in methods:
        cells = [LABELS.get(method, method)]
        for hand in hands:
            key = (engine, offset, noise, hand, method)
            group, bounds = stats.get(key), intervals.get(key, {})
            if group is None:
                cells += ["–"] * 4
                continue
            cells.append("–" if group["sr"] is None else
                         f"{group['sr']:.1f} {_interval(bounds.get('sr'), 1)}")
            for metric, digits in zip(METRICS, (1, 1, 2), strict=True):
                mean = group[f"{metric}_mean"]
                cells.append("–" if mean is None else
                             f"{mean:.{digits}f} {_interval(bounds.get(metric), digits)}")
        lines.append(cells)
    out = [f"### Bootstrap 95 % intervals: {engine}, offset {offset:g} cm, noise {noise:g}", "",
           "Grasps resampled (all episodes of a grasp together), not episodes.", ""]
    return out + markdown_table(header, lines) + [""]


def _below(a: tuple | None, b: tuple | None) -> bool:
    """Interval a lies wholly below interval b."""
    return a is not None and b is not None and a[1] < b[0]


def findings(stats: dict[tuple, dict], intervals: dict[tuple, dict]) -> list[dict]:
    """The paper's claims per (engine, offset, noise, hand) at nonzero offsets where ours,
    no_arm and open_loop ran: each claim's truth and the numbers behind it."""
    out = []
    for engine, offset, noise, hand in sorted({key[:4] for key in stats if key[1] > 0}):
        prefix = (engine, offset, noise, hand)

        def group(method, prefix=prefix):
            return stats.get((*prefix, method))

        def bounds(method, quantity, prefix=prefix):
            return intervals.get((*prefix, method), {}).get(quantity)

        ours, no_arm, open_loop = group("ours"), group("no_arm"), group("open_loop")
        if ours is None or open_loop is None or ours["pos_err_mm_mean"] is None \
                or open_loop["pos_err_mm_mean"] is None:
            continue
        pos = {m: g["pos_err_mm_mean"] for m, g in (("ours", ours), ("no_arm", no_arm),
                                                     ("open_loop", open_loop))
               if g and g["pos_err_mm_mean"] is not None}
        others = [key[4] for key in stats if key[:4] == prefix
                  and key[4] != "ours" and stats[key]["norm_wrench_mean"] is not None]
        # ours < no_arm < open loop; ours < open loop where no_arm did not run.
        order = (pos["ours"] < pos["no_arm"] < pos["open_loop"] if "no_arm" in pos
                 else pos["ours"] < pos["open_loop"])
        out.append({
            "engine": engine, "offset_cm": offset, "noise": noise, "hand": hand,
            "pos_order": order, "pos": pos,
            "pos_separates": _below(bounds("ours", "pos_err_mm"),
                                    bounds("open_loop", "pos_err_mm")),
            "wrench_lowest": all(ours["norm_wrench_mean"] <= group(m)["norm_wrench_mean"]
                                 for m in others),
            "wrench_separates": _below(bounds("ours", "norm_wrench"),
                                       bounds("open_loop", "norm_wrench")),
            "sr_not_below_open_loop": (ours["sr"] or 0.0) >= (open_loop["sr"] or 0.0),
            "sr": (ours["sr"], open_loop["sr"]),
        })
    return out


def findings_table(items: Sequence[dict]) -> list[str]:
    """Markdown: one line per engine, offset, noise and hand; 'yes' / 'no' per claim."""
    if not items:
        return []

    def mark(flag: bool) -> str:
        return "yes" if flag else "**no**"

    lines = [[f["engine"], f"{f['offset_cm']:g}", f"{f['noise']:g}", f["hand"],
              mark(f["pos_order"]) + " (" + " / ".join(f"{f['pos'][m]:.1f}" for m in
                                                       ("ours", "no_arm", "open_loop")
                                                       if m in f["pos"]) + ")",
              mark(f["pos_separates"]), mark(f["wrench_lowest"]), mark(f["wrench_separates"]),
              mark(f["sr_not_below_open_loop"]) + f" ({f['sr'][0]:.1f} vs {f['sr'][1]:.1f})"
              if None not in f["sr"] else "–"] for f in items]
    header = ["Engine", "Offset cm", "Noise", "Hand",
              "Pos: ours < no_arm < open loop (mm)", "Pos interval below open loop's",
              "Lowest wrench", "Wrench interval below open loop's", "SR ours >= open loop"]
    out = ["## The paper's findings", "",
           "At each nonzero offset: does ours have the lowest position error and wrench, with "
           "bootstrap 95 % intervals (grasps resampled) wholly below open loop's, and an SR at "
           "least open loop's?", ""]
    return out + markdown_table(header, lines) + [""]
