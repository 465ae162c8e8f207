"""The value kinds of the doc blocks (value=): one number or range inside a line of a doc.

Values (value=):
    count                          rows (status= a list)
    sr, pos, rot, wrench           over the filtered rows (same_grasps=yes as for table_v)
    sr_range, pos_range, ...       "lo-hi" of the group means; pos_median_range, ... of the
                                   medians; source=authors over the authors' rows
    matched, changed, identical,   episodes in both results and before=FOLDER: all, another
    different, moved               status, the same status and metrics, not, |dPos| > mm=
    findings_hold, findings_cells  the findings table's cells that hold, all (claims=)
    authors_matched, authors_changed, authors_valid_changed (engine=): the authors' episodes
        matched, changing outcome, of them between success and failure
    authors_within, authors_cells  SR cells within points= (5) of the authors', all
    authors_agreement              share of method= within 2 mm of the authors' Pos
    authors_gap, authors_gap_cells ours minus theirs of quantity= (bound=max or min), cells
                                   where it is at most at_most=

`value` gives the text of a value block (filters as for every block: `doc_block_inputs`).
"""

from __future__ import annotations

import statistics
from typing import TYPE_CHECKING

from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.sims.report import authors
from coorgrasp_drake.sims.report.doc_block_inputs import reference_rows
from coorgrasp_drake.sims.report.doc_block_tables import (
    CLAIMS,
    QUANTITIES,
    decimals,
    filtered_findings,
    fmt,
    same_grasps,
    stat_value,
)
from coorgrasp_drake.sims.report.stats import group_key, offset_cm, summarize

if TYPE_CHECKING:
    from coorgrasp_drake.sims.report.doc_block_inputs import Args, Folder

# Fields compared for `identical`: an episode's status and everything measured about it.
SAME_FIELDS = ("status", "pos_err_mm", "rot_err_deg", "norm_wrench", "final_force_sum",
               "lift_height", "ticks", "degraded_ticks")


def _filtered(args: Args, data: Folder) -> list[dict]:
    """The folder's rows by the filters; `same_grasps=yes`: only grasps that ran at every
    noise level (among the rows the other filters keep)."""
    if not args.flag("same_grasps"):
        keep = args.row_filter()
        return [row for row in data.rows if keep(row)]
    noise = args.number("noise")
    keep = args.row_filter(noise=False)
    rows = same_grasps([row for row in data.rows if keep(row)])
    return [row for row in rows if noise is None or float(row["noise"]) == noise]


def _pairs(args: Args) -> list[tuple[dict, dict]]:
    after, before = args.folder(), args.folder("before")
    keep = args.row_filter()
    return [(before.by_id[i], row) for i, row in after.by_id.items()
            if i in before.by_id and keep(row)]


def value(args: Args) -> str:
    kind = args.need("value")
    if kind == "count":
        statuses = args.items("status")
        return str(sum(1 for row in _filtered(args, args.folder())
                       if not statuses or row["status"] in statuses))
    if kind in QUANTITIES:
        rows = _filtered(args, args.folder())
        return fmt(stat_value(summarize(rows), kind), decimals(kind, args.number("digits"), True))
    if kind.endswith("_range"):
        return _range(args, kind.removesuffix("_range"))
    if kind in ("changed", "identical", "different", "moved", "matched"):
        pairs = _pairs(args)
        if kind == "matched":
            return str(len(pairs))
        if kind == "different":
            return str(sum(any(old.get(f) != new.get(f) for f in SAME_FIELDS)
                           for old, new in pairs))
        if kind == "changed":
            return str(sum(old["status"] != new["status"] for old, new in pairs))
        if kind == "identical":
            return str(sum(all(old.get(f) == new.get(f) for f in SAME_FIELDS)
                           for old, new in pairs))
        mm = args.number("mm", 0.1)
        return str(sum(1 for old, new in pairs if old.get("pos_err_mm") is not None
                       and new.get("pos_err_mm") is not None
                       and abs(old["pos_err_mm"] - new["pos_err_mm"]) > mm))
    if kind in ("findings_hold", "findings_cells"):  # the findings table's yes / all cells
        claims = args.items("claims", CLAIMS)
        unknown = sorted(set(claims) - set(CLAIMS))
        if unknown:
            raise InvalidInput(f"{args.block.where()}: claims {', '.join(unknown)} not among "
                               f"{', '.join(CLAIMS)}")
        items = filtered_findings(args)
        if kind == "findings_cells":
            return str(len(items) * len(claims))
        return str(sum(bool(item[claim]) for item in items for claim in claims))
    if kind.startswith("authors_"):
        return _authors_value(args, kind)
    raise InvalidInput(f"{args.block.where()}: value={kind!r} is not one of count, sr, pos, "
                       "rot, wrench, *_range, matched, changed, identical, different, moved, "
                       "findings_hold, findings_cells, authors_* (see the module docstring)")


def _range(args: Args, what: str) -> str:
    """"lo-hi" of a quantity's group means (or medians, `pos_median`) over the filtered
    groups; `source=authors` over the authors' rows instead (all of theirs, by the filters)."""
    median = what.endswith("_median")
    quantity = what.removesuffix("_median")
    if quantity not in QUANTITIES or (median and quantity == "sr"):
        raise InvalidInput(f"{args.block.where()}: value={what}_range: give sr, pos, rot, "
                           "wrench (or pos_median, rot_median, wrench_median)")
    source = args.get("source", "ours")
    if source not in ("ours", "authors"):
        raise InvalidInput(f"{args.block.where()}: source={source!r}: give ours or authors")
    keep = args.row_filter()
    if source == "authors":
        args.get("results")  # the doc's folder; the authors' rows are their per_episode.csv
        rows = [dict(row, engine=args.get("engine") or "", noise=0.0,
                     offset=row["offset_cm"] / 100.0) for row in reference_rows()]
        rows = [row for row in rows if keep(row)]
        groups: dict[tuple, list] = {}
        for row in rows:
            groups.setdefault((offset_cm(row), row["hand"], row["method"]), []).append(row)
        stats = {key: authors.summarize_reference(members) for key, members in groups.items()}
    else:
        rows = [row for row in args.folder().rows if keep(row)]
        groups = {}
        for row in rows:
            groups.setdefault(group_key(row), []).append(row)
        stats = {key: summarize(members) for key, members in groups.items()}
    field = QUANTITIES[quantity][0]
    if median:
        values = [statistics.median(done) for done in
                  ([row[field] for row in members if row["status"] == "success"
                    and row.get(field) is not None] for members in groups.values()) if done]
    else:
        values = [v for v in (stat_value(s, quantity) for s in stats.values()) if v is not None]
    if not values:
        raise InvalidInput(f"{args.block.where()}: no group has a {quantity}")
    places = decimals(quantity, args.number("digits"), True)
    low, high = f"{min(values):.{places}f}", f"{max(values):.{places}f}"
    return low if low == high else f"{low}-{high}"


def _authors_value(args: Args, kind: str) -> str:
    data = args.folder()
    engine = args.need("engine")
    comparison = data.comparison.get(engine)
    if comparison is None:
        raise InvalidInput(f"{args.block.where()}: no {engine} episode matches the authors'")
    simple = {"authors_changed": "changed", "authors_matched": "matched",
              "authors_valid_changed": "changed_valid_in_both"}
    if kind in simple:
        return str(comparison[simple[kind]])
    if kind == "authors_agreement":
        method = args.get("method", "ours")
        agreement = comparison["position_agreement"].get(method)
        if agreement is None:
            raise InvalidInput(f"{args.block.where()}: no {method} episode succeeded in both")
        within = round(agreement["within"] * agreement["n"])
        return f"{agreement['within']:.3f} ({within}/{agreement['n']})"
    if kind in ("authors_gap", "authors_gap_cells"):
        quantity = args.need("quantity")
        if quantity not in QUANTITIES:
            raise InvalidInput(f"{args.block.where()}: quantity={quantity!r}: give sr, pos, "
                               "rot or wrench")
        bound = args.get("bound", "max") if kind == "authors_gap" else "max"
        if bound not in ("max", "min"):
            raise InvalidInput(f"{args.block.where()}: bound={bound!r}: give max or min")
        hands, methods = args.items("hands"), args.items("methods")
        offsets = [float(o.removesuffix("cm")) for o in args.items("offsets")]
        gaps = [stat_value(data.stats.get((engine, off, 0.0, hand, method)), quantity)
                - stat_value(theirs, quantity)
                for (off, hand, method), theirs in comparison["groups"].items()
                if (not hands or hand in hands) and (not methods or method in methods)
                and (not offsets or off in offsets)
                and stat_value(data.stats.get((engine, off, 0.0, hand, method)), quantity)
                is not None and stat_value(theirs, quantity) is not None]
        if not gaps:
            raise InvalidInput(f"{args.block.where()}: no cell to compare")
        if kind == "authors_gap_cells":  # cells where ours is at most `at_most` above theirs
            return str(sum(gap <= args.number("at_most", 0.0) for gap in gaps))
        places = decimals(quantity, args.number("digits"), True)
        return f"{(max if bound == 'max' else min)(gaps):.{places}f}"
    if kind in ("authors_within", "authors_cells"):
        points = args.number("points", 5.0)
        pairs = [(data.stats.get((engine, off, 0.0, hand, method)), theirs)
                 for (off, hand, method), theirs in comparison["groups"].items()]
        pairs = [(ours, theirs) for ours, theirs in pairs
                 if ours and ours["sr"] is not None and theirs["sr"] is not None]
        if kind == "authors_cells":
            return str(len(pairs))
        return str(sum(abs(ours["sr"] - theirs["sr"]) <= points for ours, theirs in pairs))
    raise InvalidInput(f"{args.block.where()}: value={kind!r} is not an authors_ value")
