"""Planned grasps on disk: the package's plan JSON plus the planner's `meta`, written atomically.

A file is exactly what `coorgrasp_drake.plan_io.save_plan` writes (so `load_plan`
and `coorgrasp bench --grasps DIR` read it as any plan) with two more fields,
"source" and "meta" (the object id, seed, attempt, quality, contacts, ...), that
`load_plan` ignores and `load_planned` reads back. Files are written to a
temporary name in the same folder and renamed, so a killed run leaves either the
whole file or none.
"""

from __future__ import annotations

import json
import pathlib

from coorgrasp_drake import atomic_files
from coorgrasp_drake.json_files import read_json
from coorgrasp_drake.plan_io import PlannedGrasp, load_plan, plan_from_json, plan_to_json


def planned_json(grasp: PlannedGrasp) -> dict:
    """The file's content: `plan_to_json` plus "source" and "meta"."""
    return {**plan_to_json(grasp), "source": grasp.source, "meta": grasp.meta}


def json_text(data: dict) -> str:
    """A plan dict as text, one field a line (as `save_plan` writes)."""
    fields = ",\n ".join(f"{json.dumps(key)}: {json.dumps(value, allow_nan=False)}"
                         for key, value in data.items())
    return "{\n " + fields + "\n}\n"


def planned_text(grasp: PlannedGrasp) -> str:
    """The file's text of `grasp`."""
    return json_text(planned_json(grasp))


def grasp_from_json(data: dict, where: str = "plan") -> PlannedGrasp:
    """The PlannedGrasp of a `planned_json` dict, with its source and meta."""
    grasp = plan_from_json(data, where=where)
    return PlannedGrasp(grasp.plan, grasp.hand, grasp.object, grasp.object_pose,
                        grasp.object_scale, source=data.get("source", ""),
                        meta=dict(data.get("meta", {})))


def write_text_atomically(path: pathlib.Path, text: str) -> None:
    """`text` into `path`, its folder made if needed (coorgrasp_drake.atomic_files)."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    atomic_files.write_text_atomically(path, text)


def save_planned(grasp: PlannedGrasp, path) -> pathlib.Path:
    """Write `grasp` with its meta to `path` (atomic); returns the path."""
    path = pathlib.Path(path)
    write_text_atomically(path, planned_text(grasp))
    return path


def load_planned(path) -> PlannedGrasp:
    """A plan file with its "source" and "meta" (as `load_plan` reads the rest: relative
    mesh folders are relative to the file)."""
    path = pathlib.Path(path)
    grasp = load_plan(path)
    data = read_json(path)
    return PlannedGrasp(grasp.plan, grasp.hand, grasp.object, grasp.object_pose,
                        grasp.object_scale, source=data.get("source", ""),
                        meta=dict(data.get("meta", {})))
