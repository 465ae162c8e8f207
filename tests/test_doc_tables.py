"""The docs' generated tables and numbers equal what their committed rows give.

Every `coorgrasp:table` / `coorgrasp:value` block of README.md, docs/benchmarks.md and
docs/design-decisions.md is regenerated from its results folder (`sims/report/doc_blocks.py`)
and compared with the doc; regenerate with
`python -m coorgrasp_drake.sims.report.doc_blocks README.md docs/benchmarks.md
docs/design-decisions.md`.
"""

from __future__ import annotations

import gzip
import json
import pathlib

import pytest

from coorgrasp_drake.exceptions import InvalidInput
from coorgrasp_drake.sims.report import doc_blocks

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", ROOT / "docs" / "benchmarks.md", ROOT / "docs" / "design-decisions.md"]
SAMPLE = ROOT / "docs" / "results" / "dgn_subset_robust_mujoco332"


def _blocks():
    return [block for path in DOCS for block in doc_blocks.find_blocks(path, path.read_text())]


BLOCKS = _blocks()


@pytest.mark.parametrize("block", BLOCKS, ids=lambda b: f"{b.path.name}:{b.line}")
def test_block_equals_its_rows(block):
    try:
        expected = doc_blocks.render(block, ROOT)
    except doc_blocks.MissingReference as missing:
        pytest.skip(str(missing))
    assert block.body == expected, (
        f"{block.where()} differs from its rows; regenerate with python -m "
        f"coorgrasp_drake.sims.report.doc_blocks {block.path.relative_to(ROOT)}")


def test_the_docs_hold_generated_blocks():
    by_file = {path.name: sum(b.path == path for b in BLOCKS) for path in DOCS}
    assert by_file["benchmarks.md"] >= 20 and by_file["design-decisions.md"] >= 3 \
        and by_file["README.md"] >= 1, by_file
    assert {b.args.get("table") for b in BLOCKS} >= {"cells", "compare", "findings", "table_v"}


# -- the mechanism, on a small folder of real rows ---------------------------------------------
@pytest.fixture
def repo(tmp_path):
    """A repository with one results folder: the first 60 rows of a committed one, gzipped."""
    (tmp_path / "pyproject.toml").write_text("")
    results = tmp_path / "docs" / "results" / "small"
    results.mkdir(parents=True)
    with gzip.open(SAMPLE / "episodes.jsonl.gz", "rt") as source:
        lines = [line for line in source if line.strip()][:60]
    with gzip.open(results / "episodes.jsonl.gz", "wt") as target:
        target.writelines(lines)
    rows = [json.loads(line) for line in lines]
    return tmp_path, rows


def _doc(repo_root: pathlib.Path, text: str) -> pathlib.Path:
    path = repo_root / "docs" / "doc.md"
    path.write_text(text)
    return path


def test_update_fills_blocks_and_check_finds_a_retyped_number(repo, capsys):
    root, rows = repo
    successes = sum(row["status"] == "success" for row in rows)
    path = _doc(root, "We saw <!-- coorgrasp:value results=docs/results/small value=count "
                      "status=success -->0<!-- /coorgrasp:value --> successes.\n\n"
                      "<!-- coorgrasp:table results=docs/results/small table=cells "
                      "columns=n,sr,pos -->\n<!-- /coorgrasp:table -->\n")
    assert doc_blocks.main(["--check", str(path)]) == 1
    assert "differs from its rows" in capsys.readouterr().out
    assert doc_blocks.main([str(path)]) == 0
    text = path.read_text()
    assert f"-->{successes}<!--" in text and "| Hand | Method | n valid | SR % | Pos mm |" in text
    assert doc_blocks.main(["--check", str(path)]) == 0
    # A number retyped by hand inside a block is found, and so is an edited table cell.
    path.write_text(text.replace(f"-->{successes}<!--", f"-->{successes + 1}<!--"))
    assert doc_blocks.main(["--check", str(path)]) == 1
    line = [line for line in text.splitlines() if line.startswith("|")][2]  # first data line
    path.write_text(text.replace(line, line[:-1] + "9 |"))
    assert doc_blocks.main(["--check", str(path)]) == 1


def test_compare_counts_status_changes_between_folders(repo):
    root, rows = repo
    before = root / "docs" / "results" / "before"
    before.mkdir()
    flipped = next(row for row in rows if row["status"] == "success")
    changed = [dict(row, status="failure") if row is flipped else row for row in rows]
    with gzip.open(before / "episodes.jsonl.gz", "wt") as target:
        target.writelines(json.dumps(row) + "\n" for row in changed)
    path = _doc(root, "<!-- coorgrasp:value results=docs/results/small before=docs/results/before "
                      "value=changed -->?<!-- /coorgrasp:value --> / <!-- coorgrasp:value "
                      "results=docs/results/small before=docs/results/before value=identical "
                      "-->?<!-- /coorgrasp:value -->")
    text, _ = doc_blocks.update_text(path, path.read_text())
    assert "-->1<!-- /coorgrasp:value --> / <!-- " in text
    assert f"-->{len(rows) - 1}<!-- /coorgrasp:value -->" in text


@pytest.mark.parametrize("text, message", [
    ("<!-- coorgrasp:value results=docs/results/small value=count colour=red -->1"
     "<!-- /coorgrasp:value -->", "unknown block argument(s) colour"),
    ("<!-- coorgrasp:table results=docs/results/small table=plot -->\n<!-- /coorgrasp:table -->",
     "table='plot' is not one of"),
    ("<!-- coorgrasp:table results=docs/results/small table=cells -->\n", "without its closing"),
    ("<!-- coorgrasp:value results=docs/results/none value=count -->1<!-- /coorgrasp:value -->",
     "is not a folder"),
    ("<!-- coorgrasp:value results=docs/results/small value=count offset -->1"
     "<!-- /coorgrasp:value -->", "is not key=value"),
])
def test_bad_blocks_name_the_line_and_the_fix(repo, text, message):
    root, _ = repo
    path = _doc(root, "intro\n" + text)
    with pytest.raises(InvalidInput, match=r"doc\.md:2: .*" + message.replace("(", r"\(")
                       .replace(")", r"\)")):
        doc_blocks.update_text(path, path.read_text())


def test_bad_block_exits_2_with_one_line(repo, capsys):
    root, _ = repo
    path = _doc(root, "<!-- coorgrasp:table results=docs/results/small table=plot -->\n"
                      "<!-- /coorgrasp:table -->")
    assert doc_blocks.main(["--check", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "table='plot'" in err


def test_same_grasps_keeps_only_grasps_run_at_every_noise_level():
    def row(grasp, noise):
        return {"engine": "mujoco", "offset": 0.0, "hand": "allegro", "grasp": grasp,
                "method": "ours", "noise": noise}
    rows = [row("g0", 0.0), row("g0", 0.5), row("g1", 0.0), row("g2", 0.5)]
    assert doc_blocks.same_grasps(rows) == rows[:2]
