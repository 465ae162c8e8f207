"""Tables and numbers in markdown docs, generated from committed benchmark rows.

A block names its results folder (relative to the repository holding the doc: the nearest
folder above it with a pyproject.toml) and what to show; what lies between the markers is
rewritten from the rows, so a doc cannot drift from them:

    <!-- coorgrasp:table results=docs/results/dgn_subset table=cells engine=drake -->
    | ... generated ... |
    <!-- /coorgrasp:table -->

    ... in <!-- coorgrasp:value results=docs/results/dgn_subset value=count status=success
    -->2539<!-- /coorgrasp:value --> episodes ...      (one line in a doc)

Arguments are key=value, lists comma-separated, no spaces inside a value. Filters, for every
block: engine, offset (cm) or offsets, noise, hands, methods.

Tables (table=):
    table_ii   the report's Table II and its counts table (engine, offset, noise)
    intervals  the report's bootstrap 95 % intervals (engine, offset, noise)
    findings   the report's findings table
    table_v    the report's Table V (engine, offset; same_grasps=yes: only the grasps that ran
               at every noise level)
    cells      a line per offset, hand and method; columns= n,sr,pos,rot,wrench,counts,far
               (successes that end far from the target, stats.FAR_POS_MM);
               engines= column groups; authors=ENGINE adds the authors' stats on the episodes
               matched with that engine's rows; intervals=yes; digits= for Pos and Rot
    compare    before=FOLDER -> results per group, episodes matched by id; columns=
               n,sr,pos,rot,wrench,errors,changes (status changes)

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

`python -m coorgrasp_drake.sims.report.doc_blocks FILE...` rewrites the blocks in place;
`--check` writes nothing and exits 1 naming every block that differs from its rows. Blocks
that compare with the authors need their per_episode.csv (the dgn_subset data).
"""

from __future__ import annotations

import argparse
import difflib
import functools
import gzip
import pathlib
import re
import shutil
import statistics
import sys
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from coorgrasp_drake.controllers.registry import LABELS, TABLE_ORDER
from coorgrasp_drake.data_paths import DGN_HANDS
from coorgrasp_drake.exceptions import CoorgraspError, InvalidInput
from coorgrasp_drake.sims.bench.store import EPISODES_FILE, MANIFEST_FILE
from coorgrasp_drake.sims.episode_result import ERROR
from coorgrasp_drake.sims.report import authors, findings, tables
from coorgrasp_drake.sims.report.stats import (
    FAR_POS_MM,
    group_key,
    group_stats,
    load_results,
    offset_cm,
    ordered,
    summarize,
)

BLOCK = re.compile(r"<!-- coorgrasp:(?P<kind>table|value) (?P<args>[^>]*?) -->"
                   r"(?P<body>.*?)<!-- /coorgrasp:(?P=kind) -->", re.DOTALL)
OPENING = re.compile(r"<!-- coorgrasp:(table|value)\b")
# Fields compared for `identical`: an episode's status and everything measured about it.
SAME_FIELDS = ("status", "pos_err_mm", "rot_err_deg", "norm_wrench", "final_force_sum",
               "lift_height", "ticks", "degraded_ticks")
FILTERS = ("engine", "offset", "offsets", "noise", "hands", "methods")


class MissingReference(CoorgraspError):
    """A block compares with the authors' per_episode.csv, which is not on this machine."""


@dataclass(frozen=True)
class Block:
    """One marked block of a doc: where it is, what it asks for, what it holds now."""

    path: pathlib.Path
    line: int
    kind: str
    args: dict
    body: str
    start: int
    end: int

    def where(self) -> str:
        return f"{self.path}:{self.line}"


# -- rows, cached per folder -------------------------------------------------------------------
class Folder:
    """The rows of one results folder and what the report computes from them, computed once."""

    def __init__(self, path: pathlib.Path):
        self.path = path
        self.rows, self.manifest = _load(path)

    @functools.cached_property
    def by_id(self) -> dict[str, dict]:
        return {row["id"]: row for row in self.rows}

    @functools.cached_property
    def stats(self) -> dict[tuple, dict]:
        return group_stats(self.rows)

    @functools.cached_property
    def intervals(self) -> dict[tuple, dict]:
        return findings.group_intervals(self.rows)

    @functools.cached_property
    def comparison(self) -> dict:
        return authors.compare_reference(self.rows, _reference_rows())


@functools.cache
def folder(path: pathlib.Path) -> Folder:
    return Folder(path)


def _load(path: pathlib.Path) -> tuple[list[dict], dict]:
    """load_results of a folder; committed folders hold episodes.jsonl.gz, read the same way."""
    if (path / EPISODES_FILE).is_file() or not (path / f"{EPISODES_FILE}.gz").is_file():
        return load_results(path)
    with tempfile.TemporaryDirectory() as scratch:
        scratch = pathlib.Path(scratch)
        with gzip.open(path / f"{EPISODES_FILE}.gz", "rb") as source, \
                (scratch / EPISODES_FILE).open("wb") as target:
            shutil.copyfileobj(source, target)
        if (path / MANIFEST_FILE).is_file():
            shutil.copy(path / MANIFEST_FILE, scratch / MANIFEST_FILE)
        return load_results(scratch)


@functools.cache
def _reference_rows() -> tuple[dict, ...]:
    path = authors.default_reference()
    if path is None:
        raise MissingReference("the authors' per_episode.csv (dgn_subset/reference_results) is "
                               "not here; set $COORGRASP_DGN_ROOT to regenerate this block")
    return tuple(authors.load_reference(path))


# -- parsing -----------------------------------------------------------------------------------
def parse_args(text: str, where: str) -> dict:
    args = {}
    for item in text.split():
        key, sep, value = item.partition("=")
        if not sep or not key or not value:
            raise InvalidInput(f"{where}: block argument {item!r} is not key=value (no spaces "
                               "inside a value; lists are comma-separated)")
        if key in args:
            raise InvalidInput(f"{where}: block argument {key!r} given twice")
        args[key] = value
    return args


def find_blocks(path: pathlib.Path, text: str) -> list[Block]:
    """Every marked block of `text`; an opening marker without its closing one is an error."""
    blocks, covered = [], []
    for match in BLOCK.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        where = f"{path}:{line}"
        blocks.append(Block(path, line, match["kind"], parse_args(match["args"], where),
                            match["body"], match.start("body"), match.end("body")))
        covered.append((match.start(), match.end()))
    for opening in OPENING.finditer(text):
        if not any(start <= opening.start() < end for start, end in covered):
            line = text.count("\n", 0, opening.start()) + 1
            raise InvalidInput(f"{path}:{line}: a coorgrasp:{opening[1]} marker without its "
                               f"closing <!-- /coorgrasp:{opening[1]} --> (or a '>' inside it)")
    return blocks


def repo_root(path: pathlib.Path) -> pathlib.Path:
    """The nearest folder above `path` holding pyproject.toml (block paths are relative to it)."""
    for parent in pathlib.Path(path).resolve().parents:
        if (parent / "pyproject.toml").is_file():
            return parent
    return pathlib.Path(path).resolve().parent


# -- filters and formatting --------------------------------------------------------------------
class Args:
    """A block's arguments, each read once; unread ones are reported as unknown."""

    def __init__(self, block: Block, root: pathlib.Path):
        self.block, self.root, self.values, self.read = block, root, dict(block.args), set()

    def get(self, key: str, default=None):
        self.read.add(key)
        return self.values.get(key, default)

    def need(self, key: str) -> str:
        value = self.get(key)
        if value is None:
            raise InvalidInput(f"{self.block.where()}: this block needs {key}=...")
        return value

    def items(self, key: str, default: Sequence[str] = ()) -> list[str]:
        value = self.get(key)
        return value.split(",") if value else list(default)

    def number(self, key: str, default: float | None = None) -> float | None:
        value = self.get(key)
        if value is None:
            return default
        try:
            return float(value.removesuffix("cm"))
        except ValueError:
            raise InvalidInput(f"{self.block.where()}: {key}={value!r} is not a number") from None

    def folder(self, key: str = "results") -> Folder:
        path = self.root / self.need(key)
        if not path.is_dir():
            raise InvalidInput(f"{self.block.where()}: {key}={self.values[key]} is not a folder "
                               f"under {self.root}")
        return folder(path.resolve())

    def flag(self, key: str) -> bool:
        value = self.get(key, "no")
        if value not in ("yes", "no"):
            raise InvalidInput(f"{self.block.where()}: {key}={value!r}: give yes or no")
        return value == "yes"

    def check_all_read(self) -> None:
        unknown = sorted(set(self.values) - self.read)
        if unknown:
            raise InvalidInput(f"{self.block.where()}: unknown block argument(s) "
                               f"{', '.join(unknown)} for {self.block.kind} "
                               f"{self.values.get(self.block.kind)}")

    def row_filter(self, noise: bool = True) -> Callable[[dict], bool]:
        """The filters engine, offset(s) cm, noise (unless `noise` is False), hands, methods."""
        engine, noise = self.get("engine"), self.number("noise") if noise else None
        offsets = [self.number("offset")] if self.get("offset") is not None else \
            [float(o.removesuffix("cm")) for o in self.items("offsets")]
        hands, methods = self.items("hands"), self.items("methods")

        def keep(row: dict) -> bool:
            return ((engine is None or row["engine"] == engine)
                    and (not offsets or offset_cm(row) in offsets)
                    and (noise is None or float(row["noise"]) == noise)
                    and (not hands or row["hand"] in hands)
                    and (not methods or row["method"] in methods))
        return keep


def fmt(value: float | None, digits: int) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def bounds_text(bounds, digits: int) -> str:
    return "" if bounds is None else f" [{bounds[0]:.{digits}f}, {bounds[1]:.{digits}f}]"


QUANTITIES = {"sr": ("sr", 1, "SR %"), "pos": ("pos_err_mm", 1, "Pos mm"),
              "rot": ("rot_err_deg", 1, "Rot °"), "wrench": ("norm_wrench", 2, "Wrench")}


def stat_value(stats: dict | None, quantity: str) -> float | None:
    if stats is None:
        return None
    field = QUANTITIES[quantity][0]
    return stats["sr"] if field == "sr" else stats[f"{field}_mean"]


def valid(stats: dict | None) -> int | None:
    if stats is None:
        return None
    return stats["success"] + stats.get("failure", 0) + stats.get("solver_degraded", 0)


def hand_label(hand: str) -> str:
    return {"shadow": "Shadow", "allegro": "Allegro", "leap_tac3d": "LEAP-Tac3D",
            "leap": "LEAP", "builtin": "builtin"}.get(hand, hand)


def cell_keys(keys, keep_offsets, hands, methods) -> list[tuple]:
    """(offset, hand, method) in the paper's order, from group keys (engine, off, noise, ...)."""
    present = {(k[1], k[3], k[4]) for k in keys}
    hand_order = ordered({k[1] for k in present}, DGN_HANDS)
    method_order = ordered({k[2] for k in present}, TABLE_ORDER)
    out = [k for k in present if (not keep_offsets or k[0] in keep_offsets)
           and (not hands or k[1] in hands) and (not methods or k[2] in methods)]
    return sorted(out, key=lambda k: (k[0], hand_order.index(k[1]), method_order.index(k[2])))


# -- tables ------------------------------------------------------------------------------------
def _table_only(lines: Sequence[str]) -> list[str]:
    """The report's lines from its first table on (its headings belong to report.md)."""
    lines = list(lines)
    first = next((i for i, line in enumerate(lines) if line.startswith("|")), len(lines))
    out = lines[first:]
    while out and not out[-1].strip():
        out.pop()
    return out


def _setting(args: Args) -> tuple[str, float, float]:
    return args.need("engine"), args.number("offset", 0.0), args.number("noise", 0.0)


def table_ii(args: Args) -> list[str]:
    data = args.folder()
    return _table_only(tables.table_ii(data.stats, *_setting(args)))


def intervals_table(args: Args) -> list[str]:
    data = args.folder()
    return _table_only(findings.interval_table(data.stats, data.intervals, *_setting(args)))


CLAIMS = ("pos_order", "pos_separates", "wrench_lowest", "wrench_separates",
          "sr_not_below_open_loop")


def _findings(args: Args) -> list[dict]:
    data = args.folder()
    engine, offset, noise = args.get("engine"), args.number("offset"), args.number("noise")
    hands = args.items("hands")
    items = [f for f in findings.findings(data.stats, data.intervals)
             if (engine is None or f["engine"] == engine)
             and (offset is None or f["offset_cm"] == offset)
             and (noise is None or f["noise"] == noise) and (not hands or f["hand"] in hands)]
    if not items:
        raise InvalidInput(f"{args.block.where()}: no findings for these filters")
    return items


def findings_block(args: Args) -> list[str]:
    return _table_only(findings.findings_table(_findings(args)))


def table_v_block(args: Args) -> list[str]:
    data = args.folder()
    engine, offset = args.need("engine"), args.number("offset", 0.0)
    rows = [r for r in data.rows if r["engine"] == engine and offset_cm(r) == offset]
    if args.flag("same_grasps"):
        rows = same_grasps(rows)
    lines = _table_only(tables.table_v(rows))
    if not lines:
        raise InvalidInput(f"{args.block.where()}: fewer than two noise levels in these rows")
    return lines


def same_grasps(rows: Sequence[dict]) -> list[dict]:
    """The rows of the (engine, offset, hand, grasp, method)s that ran at every noise level."""
    noises = {float(r["noise"]) for r in rows}
    levels: dict[tuple, set] = {}

    def key(row: dict) -> tuple:
        return row["engine"], offset_cm(row), row["hand"], row["grasp"], row["method"]
    for row in rows:
        levels.setdefault(key(row), set()).add(float(row["noise"]))
    return [row for row in rows if levels[key(row)] == noises]


def cells(args: Args) -> list[str]:
    """One line per (offset, hand, method); per column quantity one cell per engine."""
    data = args.folder()
    keep = args.row_filter()
    rows = [row for row in data.rows if keep(row)]
    if not rows:
        raise InvalidInput(f"{args.block.where()}: no rows match these filters")
    engines = args.items("engines", [args.get("engine")] if args.get("engine")
                         else ordered({r["engine"] for r in rows}, ("mujoco", "drake")))
    noise = args.number("noise", 0.0)
    columns = args.items("columns", ["n", "sr", "pos", "rot", "wrench"])
    with_intervals, digits = args.flag("intervals"), args.number("digits")
    reference = args.get("authors")
    stats = group_stats(rows)
    groups = cell_keys([k for k in stats if k[2] == noise], (), (), ())
    offsets = {k[0] for k in groups}
    sources = [*engines, *(["authors"] if reference else [])]
    label = (lambda src: f" {src}") if len(sources) > 1 else (lambda src: "")
    header = ([] if len(offsets) == 1 else ["Offset cm"]) + ["Hand", "Method"]
    for column in columns:
        if column not in ("n", "counts", "far", *QUANTITIES):
            raise InvalidInput(f"{args.block.where()}: column {column!r} is not one of n, "
                               "counts, far, sr, pos, rot, wrench")
        name = {"n": "n valid", "counts": "s/f/deg/inv/err",
                "far": f"successes > {FAR_POS_MM:g} mm"}.get(column) or QUANTITIES[column][2]
        header += [f"{name}{label(src)}" for src in sources if src != "authors"
                   or column in ("n", *QUANTITIES)]
    theirs = data.comparison.get(reference, {}).get("groups", {}) if reference else {}
    lines = []
    for offset, hand, method in groups:
        line = ([] if len(offsets) == 1 else [f"{offset:g}"]) + [hand_label(hand),
                                                                  LABELS.get(method, method)]
        for column in columns:
            for src in sources:
                if src == "authors":
                    if column in ("counts", "far"):
                        continue
                    group = theirs.get((offset, hand, method))
                    line.append(_authors_cell(group, column, digits))
                    continue
                key = (src, offset, noise, hand, method)
                line.append(_cell(stats.get(key), data.intervals.get(key) if with_intervals
                                  else None, column, digits))
        lines.append(line)
    return tables.markdown_table(header, lines)


def _digits(column: str, digits: float | None, every: bool = False) -> int:
    """Decimals of a quantity: `digits` for Pos and Rot in tables, for any one value."""
    base = QUANTITIES[column][1]
    return int(digits) if digits is not None and (every or column in ("pos", "rot")) else base


def _cell(group: dict | None, bounds: dict | None, column: str, digits) -> str:
    if group is None:
        return "–"
    if column == "n":
        return str(valid(group))
    if column == "counts":
        return tables.counts_cell(group)
    if column == "far":
        return str(group["far_successes"])
    places = _digits(column, digits)
    value = stat_value(group, column)
    if value is None:
        return "–"
    interval = bounds_text((bounds or {}).get(QUANTITIES[column][0]), places) if bounds else ""
    return f"{value:.{places}f}{interval}"


def _authors_cell(group: dict | None, column: str, digits) -> str:
    if group is None:
        return "–"
    if column == "n":
        return str(group["success"] + group["failure"])
    return fmt(stat_value(group, column), _digits(column, digits))


def compare(args: Args) -> list[str]:
    """Per group in both folders: before -> after, and the status changes between them."""
    after, before = args.folder(), args.folder("before")
    keep = args.row_filter()
    columns = args.items("columns", ["n", "sr", "pos", "rot", "wrench", "errors", "changes"])
    digits = args.number("digits")
    ids = [i for i, row in after.by_id.items() if i in before.by_id and keep(row)]
    if not ids:
        raise InvalidInput(f"{args.block.where()}: no episode id is in both folders")
    new = group_stats([after.by_id[i] for i in ids])
    old = group_stats([before.by_id[i] for i in ids])
    changes: dict[tuple, int] = {}
    for i in ids:
        key = group_key(after.by_id[i])
        changes[key] = changes.get(key, 0) + (after.by_id[i]["status"]
                                              != before.by_id[i]["status"])
    engines = {k[0] for k in new}
    noises = {k[2] for k in new}
    order = cell_keys(new, (), (), ())
    offsets = {k[0] for k in order}
    header = ((["Engine"] if len(engines) > 1 else []) + ([] if len(offsets) == 1 else
                                                          ["Offset cm"]) + ["Hand", "Method"])
    names = {"n": "n", "errors": "errors", "changes": "status changes"}
    for column in columns:
        if column not in (*names, *QUANTITIES):
            raise InvalidInput(f"{args.block.where()}: column {column!r} is not one of n, sr, "
                               "pos, rot, wrench, errors, changes")
        header.append(names.get(column) or QUANTITIES[column][2])
    lines = []
    for engine in ordered(engines, ("mujoco", "drake")):
        for noise in sorted(noises):
            for offset, hand, method in order:
                key = (engine, offset, noise, hand, method)
                if key not in new:
                    continue
                line = (([engine] if len(engines) > 1 else [])
                        + ([] if len(offsets) == 1 else [f"{offset:g}"])
                        + [hand_label(hand), LABELS.get(method, method)])
                for column in columns:
                    if column == "n":
                        line.append(str(new[key]["n"]))
                    elif column == "errors":
                        line.append(f"{old[key][ERROR]} -> {new[key][ERROR]}")
                    elif column == "changes":
                        line.append(str(changes[key]))
                    else:
                        places = _digits(column, digits)
                        line.append(f"{fmt(stat_value(old[key], column), places)} -> "
                                    f"{fmt(stat_value(new[key], column), places)}")
                lines.append(line)
    return tables.markdown_table(header, lines)


TABLES = {"table_ii": table_ii, "intervals": intervals_table, "findings": findings_block,
          "table_v": table_v_block, "cells": cells, "compare": compare}


# -- values ------------------------------------------------------------------------------------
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
        return fmt(stat_value(summarize(rows), kind), _digits(kind, args.number("digits"), True))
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
        items = _findings(args)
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
                     offset=row["offset_cm"] / 100.0) for row in _reference_rows()]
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
    places = _digits(quantity, args.number("digits"), True)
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
        places = _digits(quantity, args.number("digits"), True)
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


# -- documents ---------------------------------------------------------------------------------
def render(block: Block, root: pathlib.Path) -> str:
    """The body `block` should hold, from its rows."""
    args = Args(block, root)
    if block.kind == "value":
        text = value(args)
    else:
        name = args.need("table")
        if name not in TABLES:
            raise InvalidInput(f"{block.where()}: table={name!r} is not one of "
                               f"{', '.join(TABLES)}")
        text = "\n" + "\n".join(TABLES[name](args)) + "\n"
    args.check_all_read()
    return text


def update_text(path: pathlib.Path, text: str) -> tuple[str, list[tuple[Block, str]]]:
    """`text` with every block regenerated, and the blocks whose body changed (block, new)."""
    root = repo_root(path)
    out, last, changed = [], 0, []
    for block in find_blocks(path, text):
        body = render(block, root)
        if body != block.body:
            changed.append((block, body))
        out += [text[last:block.start], body]
        last = block.end
    return "".join(out + [text[last:]]), changed


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m coorgrasp_drake.sims.report.doc_blocks",
        description="Regenerate the coorgrasp:table / coorgrasp:value blocks of markdown files "
                    "from their committed rows.")
    parser.add_argument("files", nargs="+", type=pathlib.Path)
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a block differs from its rows")
    options = parser.parse_args(argv)
    stale = 0
    try:
        for path in options.files:
            if not path.is_file():
                raise InvalidInput(f"{path} is not a file")
            text = path.read_text()
            new_text, changed = update_text(path, text)
            for block, body in changed:
                stale += 1
                print(f"{block.where()}: {block.kind} {block.args.get(block.kind)} "
                      f"{'differs from' if options.check else 'regenerated from'} its rows")
                if options.check:
                    sys.stdout.writelines(difflib.unified_diff(
                        block.body.splitlines(True), body.splitlines(True), "doc", "rows"))
            if changed and not options.check:
                path.write_text(new_text)
    except CoorgraspError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 1 if options.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
