"""What a doc block reads: its arguments and the rows of its results folders.

`Args` reads each argument once (so that unread ones are reported as unknown) and gives the
filters every block takes (engine, offset cm or offsets, noise, hands, methods). `Folder`
holds a results folder's rows and what the report computes from them, loaded once per
folder; the authors' rows (their per_episode.csv) are loaded once too, when a block needs them.
"""

from __future__ import annotations

import functools
import pathlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from coorgrasp_drake.exceptions import CoorgraspError, InvalidInput
from coorgrasp_drake.sims.report import authors, findings
from coorgrasp_drake.sims.report.stats import group_stats, load_results, offset_cm

if TYPE_CHECKING:
    from coorgrasp_drake.sims.report.doc_blocks import Block


class MissingReference(CoorgraspError):
    """A block compares with the authors' per_episode.csv, which is not on this machine."""


# -- rows, cached per folder -------------------------------------------------------------------
class Folder:
    """The rows of one results folder and what the report computes from them, computed once."""

    def __init__(self, path: pathlib.Path):
        self.path = path
        self.rows, self.manifest = load_results(path)  # reads episodes.jsonl.gz as it is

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
        return authors.compare_reference(self.rows, reference_rows())


@functools.cache
def folder(path: pathlib.Path) -> Folder:
    return Folder(path)


@functools.cache
def reference_rows() -> tuple[dict, ...]:
    path = authors.default_reference()
    if path is None:
        raise MissingReference("the authors' per_episode.csv (dgn_subset/reference_results) is "
                               "not here; set $COORGRASP_DGN_ROOT to regenerate this block")
    return tuple(authors.load_reference(path))


# -- arguments and filters --------------------------------------------------------------------
FILTERS = ("engine", "offset", "offsets", "noise", "hands", "methods")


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
