"""The report's statistics can be trusted: intervals over grasps, far successes shown beside SR,
no NaN printed, and malformed results folders as one line and exit 2 (`coorgrasp report`)."""

import csv
import gzip
import json
import pathlib
import random

import pytest
from matplotlib.figure import Figure

from coorgrasp_drake.sims.bench.spec import episode_id
from coorgrasp_drake.sims.cli import main
from coorgrasp_drake.sims.report import write_report
from coorgrasp_drake.sims.report.findings import bootstrap_mean, grasp_intervals
from coorgrasp_drake.sims.report.stats import FAR_POS_MM, summarize
from coorgrasp_drake.sims.report.tables import metric_cells


def row(engine="drake", hand="shadow", method="ours", grasp="g0", offset=0.02, direction=0,
        noise=0.0, status="success", pos=2.0, rot=1.0, wrench=0.1) -> dict:
    valid = status in ("success", "failure", "solver_degraded")
    return {"id": episode_id(engine, hand, method, grasp, offset, direction, noise),
            "config_hash": "0", "settings_hash": "s", "grasp": grasp, "name": grasp,
            "hand": hand, "method": method, "engine": engine, "offset": offset,
            "direction": direction, "noise": noise, "seed": 1, "status": status,
            "success": status == "success", "pos_err_mm": pos if valid else None,
            "rot_err_deg": rot if valid else None, "norm_wrench": wrench if valid else None,
            "wall_s": 1.0, "worker_s": 1.0, "solver_ms_mean": 5.0, "peak_rss_mb": 300.0,
            "worker_pid": 11, "worker_host": "h", "message": ""}


def write(folder: pathlib.Path, rows, manifest: str | None = None) -> pathlib.Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "episodes.jsonl").write_text("".join(
        (r if isinstance(r, str) else json.dumps(r)) + "\n" for r in rows))
    if manifest is not None:
        (folder / "manifest.json").write_text(manifest)
    return folder


def report_json(folder: pathlib.Path) -> dict:
    return json.loads((folder / "report.json").read_text())


def group(report: dict, **key) -> dict:
    return next(g for g in report["groups"] if all(g[k] == v for k, v in key.items()))


def run_report(folder: pathlib.Path, capsys) -> tuple[int, str]:
    code = main(["report", str(folder), "--no-reference"])
    return code, capsys.readouterr().err


# -- intervals over grasps --------------------------------------------------------------------
def test_intervals_resample_grasps_not_their_identical_episodes(tmp_path):
    # Two grasps, each with 8 identical episodes: 16 episodes but only 2 independent units.
    rows = [row(grasp="a", direction=d, pos=1.0) for d in range(8)]
    rows += [row(grasp="b", direction=d, pos=9.0) for d in range(8)]
    rows += [row(method="open_loop", grasp="a", direction=d) for d in range(8)]
    rows += [row(method="open_loop", grasp="b", direction=d, status="failure") for d in range(8)]
    write_report(write(tmp_path / "r", rows))
    report = report_json(tmp_path / "r")
    ours = group(report, method="ours")["intervals"]
    # Resampling 2 grasps gives means 1, 5 or 9 (p = 1/4, 1/2, 1/4): the interval spans both.
    # Resampling the 16 episodes would give about 5 +- 1.96 * 4 / 4 mm.
    assert ours["pos_err_mm"] == pytest.approx([1.0, 9.0])
    assert group(report, method="open_loop")["intervals"]["sr"] == pytest.approx([0.0, 100.0])
    assert bootstrap_mean([r["pos_err_mm"] for r in rows[:16]])[1] < 8.0  # what episodes give
    write_report(tmp_path / "r")
    assert report_json(tmp_path / "r")["groups"] == report["groups"]  # seeded
    assert "Grasps resampled" in (tmp_path / "r" / "report.md").read_text()


def test_a_separation_that_only_episode_resampling_gives_is_not_a_finding(tmp_path):
    # Five grasps per method, each grasp's 8 directions alike: ours 2..10 mm, open loop 5..13.
    rows = [row(method=method, grasp=f"g{g}", direction=d, pos=base + 2.0 * g,
                wrench=wrench + 0.1 * g)
            for method, base, wrench in (("ours", 2.0, 0.1), ("no_arm", 3.0, 0.2),
                                         ("open_loop", 5.0, 0.25))
            for g in range(5) for d in range(8)]
    for metric in ("pos_err_mm", "norm_wrench"):  # episodes resampled: separate intervals
        ours, open_loop = ([r[metric] for r in rows if r["method"] == m]
                           for m in ("ours", "open_loop"))
        assert bootstrap_mean(ours)[1] < bootstrap_mean(open_loop)[0]
    write_report(write(tmp_path / "r", rows))
    (finding,) = report_json(tmp_path / "r")["findings"]
    assert finding["pos_order"] and finding["wrench_lowest"]
    assert not finding["pos_separates"] and not finding["wrench_separates"]


def test_a_pooled_group_resamples_the_grasps_of_each_hand():
    # The same grasp name on two hands is two grasps.
    rows = [row(hand=hand, grasp="g0", direction=d, pos=pos) for hand, pos in
            (("shadow", 1.0), ("allegro", 3.0)) for d in range(8)]
    assert grasp_intervals(rows)["pos_err_mm"] == pytest.approx([1.0, 3.0])
    assert grasp_intervals(rows[:8])["pos_err_mm"] is None  # one grasp: no interval over grasps


# -- successes far from the target ------------------------------------------------------------
def test_successes_far_from_the_target_are_counted_beside_the_success_rate(tmp_path):
    rows = [row(grasp=f"g{g}", direction=d) for g in range(3) for d in range(8)]
    rows[5] = {**rows[5], "pos_err_mm": 399.0, "rot_err_deg": 98.0}
    rows[6] = {**rows[6], "pos_err_mm": FAR_POS_MM}  # at the threshold: not far
    rows += [row(hand="allegro", grasp="g0", direction=d) for d in range(8)]
    write_report(write(tmp_path / "r", rows))
    report = report_json(tmp_path / "r")
    shadow = group(report, hand="shadow")
    assert shadow["sr"] == 100.0  # the paper's success test still counts it
    assert (shadow["far_successes"], shadow["pos_err_mm_max"], shadow["rot_err_deg_max"]) == \
        (1, 399.0, 98.0)
    assert group(report, hand="allegro")["far_successes"] == 0
    text = (tmp_path / "r" / "report.md").read_text()
    table = text.split("### Table II: drake, offset 2 cm, noise 0")[1].split("###")[0]
    assert f"more than {FAR_POS_MM:g} mm from the target" in table
    assert "Ours shadow 1 (max Pos 399 mm, max Rot 98°)" in table and "allegro 0" not in table
    rows += [{**r, "noise": 0.1, "id": r["id"].replace("noise0", "noise0.1")} for r in rows]
    write_report(write(tmp_path / "noise", rows))
    table_v = (tmp_path / "noise" / "report.md").read_text().split("### Table V")[1]
    assert "Ours noise 0 1 (max Pos 399 mm" in table_v and "Ours noise 0.1 1 (" in table_v
    with (tmp_path / "r" / "report.csv").open() as handle:
        lines = {line["hand"]: line for line in csv.DictReader(handle)}
    assert (lines["shadow"]["far_successes"], lines["allegro"]["far_successes"]) == ("1", "0")
    assert float(lines["shadow"]["pos_err_mm_max"]) == 399.0


# -- NaN and unknown statuses -----------------------------------------------------------------
def test_a_metric_without_a_finite_value_is_a_dash_not_nan():
    stats = summarize([{**row(), "pos_err_mm": float("nan"), "rot_err_deg": float("inf")}])
    assert metric_cells(stats)[:2] == ["–", "–"]
    stats = summarize([row(pos=2.0), {**row(direction=1), "pos_err_mm": float("nan")}])
    assert stats["pos_err_mm_mean"] == 2.0


def test_the_report_never_prints_nan_and_refuses_an_unknown_status(tmp_path, capsys):
    good = json.dumps(row(method="open_loop"))
    nan_row = json.dumps(row()).replace('"pos_err_mm": 2.0', '"pos_err_mm": NaN') \
        .replace('"norm_wrench": 0.1', '"norm_wrench": Infinity')
    folder = write(tmp_path / "nan", [nan_row, good])
    code, err = run_report(folder, capsys)
    if code == 0:  # rows with NaN may also be refused by the store, as one line
        tables = (folder / "report.md").read_text().split("\n", 1)[1]
        assert "nan" not in tables.lower() and " inf" not in tables.lower()
        assert "| Ours | 100.0 (1/1) | – | 1.0 ± 0.0 | – |" in tables
    else:
        assert code == 2 and len(err.strip().splitlines()) == 1
    folder = write(tmp_path / "status", [good, {**row(), "status": "splendid"}])
    code, err = run_report(folder, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "splendid" in err or "status" in err


# -- malformed folders --------------------------------------------------------------------------
def _good_rows() -> list[dict]:
    return [row(engine=e, hand=h, method=m, grasp=f"g{g}", direction=d,
                status="failure" if (g + d) % 3 == 0 else "success", pos=1.0 + g + 0.1 * d)
            for e in ("drake", "mujoco") for h in ("shadow", "allegro")
            for m in ("ours", "no_arm", "open_loop") for g in range(2) for d in range(2)]


FIXED_CASES = {
    "empty folder": ({}, 2),
    "empty episodes.jsonl": ({"episodes.jsonl": b""}, 2),
    "only blank lines": ({"episodes.jsonl": b"\n\n"}, 2),
    "only a manifest": ({"manifest.json": b'{"format": "coorgrasp-bench/1"}'}, 2),
    "rows as a folder": ({"episodes.jsonl/": None}, 2),
    "a JSON list row": ({"episodes.jsonl": b"[1, 2]\n"}, 2),
    "an empty object row": ({"episodes.jsonl": b"{}\n"}, 2),
    "invalid UTF-8": ({"episodes.jsonl": b'{"id": "\xff\xfe"}\n'}, 2),
    "not JSON": ({"episodes.jsonl": b"hello\n"}, 2),
    "not gzip": ({"episodes.jsonl.gz": b"hello\n"}, 2),
}


def _rows_bytes(rows) -> bytes:
    return "".join(json.dumps(r) + "\n" for r in rows).encode()


def _generated_cases(seed: int, count: int) -> dict:
    """Seeded results folders around valid rows: one engine, all invalid or failed, damaged
    manifests, and rows with a field dropped or of another type."""
    rng = random.Random(seed)
    rows = _good_rows()
    cases = {
        "one engine only": ({"episodes.jsonl": _rows_bytes(r for r in rows
                                                           if r["engine"] == "drake")}, 0),
        "all invalid": ({"episodes.jsonl": _rows_bytes(
            {**r, "status": "invalid_initialization", "pos_err_mm": None} for r in rows)}, 0),
        "all error": ({"episodes.jsonl": _rows_bytes(
            {**r, "status": "error", "pos_err_mm": None, "rot_err_deg": None,
             "norm_wrench": None, "wall_s": None, "message": "boom"} for r in rows)}, 0),
        "all failure": ({"episodes.jsonl": _rows_bytes({**r, "status": "failure"}
                                                       for r in rows)}, 0),
        "one offset, one row": ({"episodes.jsonl": _rows_bytes(rows[:1])}, 0),
    }
    manifests = [b"{nope", b"[1, 2]", b'{"runs": [1, "x"], "versions": 3, "machine": []}',
                 b'{"versions": {"git": "abc"}, "runs": [{"executor": 5, "elapsed_s": "x"}]}',
                 b"\xff\xfe", b"", b"null", b"[" * 5000]
    for i, manifest in enumerate(manifests):
        cases[f"damaged manifest {i}"] = ({"episodes.jsonl": _rows_bytes(rows),
                                           "manifest.json": manifest}, 0)
    fields = ["id", "status", "engine", "hand", "method", "offset", "noise", "direction",
              "pos_err_mm", "rot_err_deg", "norm_wrench", "wall_s", "worker_s", "peak_rss_mb",
              "solver_ms_mean", "message", "worker_pid", "grasp"]
    values = [None, "x", "", 3, -1.5, True, [], {}, [1.0], "nan", 10**400]
    for i in range(count):
        mutated = [dict(r) for r in rows]
        target = rng.randrange(len(mutated))
        field = rng.choice(fields)
        if rng.random() < 0.3:
            mutated[target].pop(field, None)
            what = f"without {field}"
        else:
            mutated[target][field] = rng.choice(values)
            what = f"{field}={mutated[target][field]!r}"
        cases[f"generated {i}: row {target + 1} {what}"] = (
            {"episodes.jsonl": _rows_bytes(mutated)}, None)
    return cases


@pytest.mark.parametrize("seed", [0])
def test_malformed_results_folders_give_one_line_and_exit_2(tmp_path, capsys, monkeypatch, seed):
    # The figures are drawn, not rendered to PNG (the slow part, and not what is tested).
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **_: pathlib.Path(path).write_bytes(
        b"png"))
    cases = {**FIXED_CASES, **_generated_cases(seed, 40)}
    outcomes = {}
    for number, (name, (files, expected)) in enumerate(cases.items()):
        folder = tmp_path / f"case{number}"
        folder.mkdir()
        for filename, content in files.items():
            if content is None:
                (folder / filename).mkdir()
            else:
                (folder / filename).write_bytes(content)
        code, err = run_report(folder, capsys)  # a traceback fails the test here
        outcomes[name] = code
        assert code in (0, 2), name
        if expected is not None:
            assert code == expected, (name, err)
        if code == 2:
            assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, name
            assert err.startswith("coorgrasp report: error: "), name
        else:
            text = (folder / "report.md").read_text().split("\n", 1)[1].lower()
            assert "nan" not in text, name
            if "manifest" in name:
                assert "manifest.json is " in text and "ignored" in text, name
    assert list(outcomes.values()).count(2) >= len(FIXED_CASES) + 5  # mutations are refused


def test_committed_gzipped_rows_are_read_as_they_are(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(Figure, "savefig", lambda self, path, **_: pathlib.Path(path).write_bytes(
        b"png"))
    rows = _good_rows()
    plain = write(tmp_path / "plain" / "results", rows)
    zipped = tmp_path / "zipped" / "results"
    zipped.mkdir(parents=True)
    with gzip.open(zipped / "episodes.jsonl.gz", "wb") as handle:
        handle.write(_rows_bytes(rows))
    for folder in (plain, zipped):
        assert run_report(folder, capsys)[0] == 0
    assert (plain / "report.md").read_text() == (zipped / "report.md").read_text()
    assert not (zipped / "episodes.jsonl").exists()  # the committed rows stay as they are
    (plain / "report.md").unlink()
    (plain / "report.md").mkdir()  # a folder where the report should go
    code, err = run_report(plain, capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "report.md" in err


def test_the_header_says_which_code_made_the_rows_and_warns_when_it_differs(tmp_path):
    fp_env = {"blas": "openblas", "kernel": "Haswell", "OPENBLAS_CORETYPE": None}
    rows = [{**r, "commit": "a" * 40, "dirty": False, "engine_version": "1.51.1",
             "fp_env": fp_env} for r in _good_rows() if r["engine"] == "drake"]
    rows[0] = {**rows[0], "commit": "b" * 40, "dirty": True,
               "fp_env": {**fp_env, "kernel": "SkylakeX", "OPENBLAS_CORETYPE": "SkylakeX"}}
    run = {"id": "20261224T130501Z-1", "versions": {"drake": "1.51.1", "git": {"commit": "a" * 40}},
           "machine": {"cpu_count": 2}, "config": {"seed": 0}, "executor": {"kind": "local"}}
    folder = write(tmp_path / "r", rows, json.dumps({"format": "coorgrasp-bench/1",
                                                      "runs": [run, {**run, "id": "r2"}]}))
    write_report(folder)
    header = (folder / "report.md").read_text().split("## Table II")[0]
    assert f"commit: {'a' * 10} x {len(rows) - 1}, {'b' * 10}, modified x 1" in header
    assert (f"openblas Haswell x {len(rows) - 1}, openblas SkylakeX (OPENBLAS_CORETYPE=SkylakeX) "
            "x 1") in header
    assert "the rows differ in commit and BLAS kernel" in header
    assert 'Runs 20261224T130501Z-1, r2: coorgrasp-drake None (git aaaaaaaaaa)' in header
    assert 'Config: `{"seed": 0}`' in header
    write_report(write(tmp_path / "old", _good_rows()))
    header = (tmp_path / "old" / "report.md").read_text().split("## Table II")[0]
    assert "commit: not recorded" in header and "Warning" not in header
