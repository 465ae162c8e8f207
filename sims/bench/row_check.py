"""The check of one row of episodes.jsonl: a dict with the fields and types `bench` writes.

`check_row(row)` returns None for a valid row, else (field, why). Required: `id` in
the episode-id shape (spec.episode_id) and agreeing with the row's own engine, hand,
method, grasp, offset, direction and noise; `status` one of episode_result.STATUSES;
`config_hash` a string. Every other known field has its type (numbers finite or null);
unknown fields may hold anything JSON but non-finite numbers or text that is not
Unicode (a lone surrogate), which no report or rewrite could write back.
"""

from __future__ import annotations

import math
import re

from coorgrasp_drake.controllers.registry import METHODS
from coorgrasp_drake.sims.bench.spec import episode_id
from coorgrasp_drake.sims.engines.registry import ENGINES
from coorgrasp_drake.sims.episode_result import STATUSES

# <engine>/<hand>/<method>/<grasp>/off<cm>/dir<i>/noise<x>; a hand may be a hand-spec path.
ID_PATTERN = re.compile(
    rf"^(?P<engine>{'|'.join(ENGINES)})/(?P<hand>.+)/(?P<method>{'|'.join(METHODS)})/"
    r"(?P<grasp>[^/]+)/off[0-9.e+-]+/dir[0-7]/noise[0-9.e+-]+$")
REQUIRED_TEXT = ("id", "config_hash", "engine", "hand", "method")
REQUIRED_NUMBERS = ("offset", "noise")
TEXT = ("settings_hash", "grasp", "object", "name", "message", "engine_version",
        "worker_host", "commit", "run_id", "package_version")
INTEGERS = ("seed", "ticks", "degraded_ticks", "worker_pid")
NUMBERS = ("pos_err_mm", "rot_err_deg", "norm_wrench", "final_force_sum", "lift_height",
           "wall_s", "sim_s", "build_s", "solver_ms_mean", "solver_ms_median",
           "balance_ms_mean", "real_time_factor", "worker_s", "peak_rss_mb", "finished_unix")
BOOLEANS = ("success", "dirty")
_TYPED = frozenset((*REQUIRED_TEXT, *REQUIRED_NUMBERS, "status", "direction", *TEXT, *INTEGERS,
                    *NUMBERS, *BOOLEANS))
MAX_NUMBER = 1e300  # larger (or 400-digit integers) is damage, not a measurement


def _number(value) -> bool:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    try:
        return math.isfinite(value) and abs(value) <= MAX_NUMBER
    except OverflowError:  # an int too large for a float
        return False


def _integer(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and abs(value) < 2**63


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _bad_value(value) -> str | None:
    """What is wrong with one scalar (None if nothing)."""
    if isinstance(value, str):
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:
            return "holds text that is not valid Unicode (a lone surrogate)"
    elif isinstance(value, float | int) and not isinstance(value, bool) and not _number(value):
        return f"is {_show(value)}, not a finite number"
    return None


def _check_values(row: dict) -> tuple[str, str] | None:
    """Every value the typed checks do not cover (unknown fields, nested values) finite and
    every text Unicode; iteratively, as rows may nest deep."""
    for field, value in row.items():
        if field in _TYPED and not isinstance(value, dict | list):
            continue  # the typed checks cover it
        problem = _bad_value(field)
        if problem is not None:
            return _show(field), problem
        stack = [value]
        while stack:
            item = stack.pop()
            if isinstance(item, dict):
                stack += list(item.keys()) + list(item.values())
            elif isinstance(item, list):
                stack += item
            else:
                problem = _bad_value(item)
                if problem is not None:
                    return field, problem
    return None


def _text(value) -> bool:
    return isinstance(value, str) and _bad_value(value) is None


def check_row(row) -> tuple[str, str] | None:
    """None if `row` is a valid episode row, else (field, what is wrong with it)."""
    if not isinstance(row, dict):
        return "the row", f"is a JSON {type(row).__name__}, not an object"
    problem = _check_values(row)
    if problem is not None:
        return problem
    for field in REQUIRED_TEXT:
        if not _text(row.get(field)) or not row[field]:
            return field, (isinstance(row.get(field), str) and _bad_value(row[field])
                           or f"is {_show(row.get(field))}, not a non-empty string")
    if row.get("status") not in STATUSES:
        return "status", f"is {_show(row.get('status'))}, not one of {', '.join(STATUSES)}"
    for field in REQUIRED_NUMBERS:
        if not _number(row.get(field)):
            return field, f"is {_show(row.get(field))}, not a finite number"
    if not _integer(row.get("direction")) or not 0 <= row["direction"] < 8:
        return "direction", f"is {_show(row.get('direction'))}, not an integer 0..7"
    for fields, test, kind in ((TEXT, _text, "a string"),
                               (INTEGERS, _integer, "an integer"),
                               (NUMBERS, _number, "a finite number"),
                               (BOOLEANS, lambda v: isinstance(v, bool), "true or false")):
        for field in fields:
            value = row.get(field)
            if value is not None and not test(value):
                return field, _bad_value(value) if isinstance(value, str) and test is _text \
                    else f"is {_show(value)}, not {kind} or null"
    if row.get("fp_env") is not None and not isinstance(row["fp_env"], dict):
        return "fp_env", f"is {_show(row['fp_env'])}, not an object or null"
    match = ID_PATTERN.match(row["id"])
    if match is None:
        return "id", (f"is {_show(row['id'])}, not an episode id "
                      "(<engine>/<hand>/<method>/<grasp>/off<cm>/dir<i>/noise<x>)")
    grasp = row.get("grasp") if isinstance(row.get("grasp"), str) else match["grasp"]
    expected = episode_id(row["engine"], row["hand"], row["method"], grasp, row["offset"],
                          row["direction"], row["noise"])
    if expected != row["id"]:
        return "id", (f"is {_show(row['id'])}, but the row's engine, hand, method, grasp, "
                      f"offset, direction and noise make {_show(expected)}")
    return None
