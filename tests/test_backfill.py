"""Provenance backfill of results folders written before rows recorded it."""

import gzip
import json
import pathlib
import subprocess
import time

import pytest

from coorgrasp_drake.sims.bench import backfill
from coorgrasp_drake.sims.bench.spec import base_scenario, scenario_settings, settings_hash

REPO = pathlib.Path(__file__).resolve().parents[1]


def _head() -> str:
    done = subprocess.run(["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True,
                          text=True)
    if done.returncode:
        pytest.skip("not a git checkout: the backfill reads the checkout's history")
    return done.stdout.strip()


def _row(engine: str, finished: float, digest: str, **extra) -> dict:
    return {"id": f"{engine}/builtin/ours/g/off0/dir0/noise0", "engine": engine,
            "settings_hash": digest, "config_hash": "0" * 16, "status": "success",
            "finished_unix": finished, **extra}


def _run(start: float, engines, text: str = "{}") -> dict:
    return {"start": "x", "start_unix": start, "end_unix": start + 10,
            "config": {"engines": list(engines), "scenario_text": text}}


def test_rows_belong_to_the_run_of_their_engine_that_started_last_before_them():
    runs = [_run(0, ["mujoco"]), _run(100, ["drake"]), _run(200, ["mujoco"])]
    assert backfill.run_of_row(_row("mujoco", 150, "h"), runs) is runs[0]
    assert backfill.run_of_row(_row("mujoco", 250, "h"), runs) is runs[2]
    assert backfill.run_of_row(_row("drake", 250, "h"), runs) is runs[1]
    assert backfill.run_of_row(_row("drake", 50, "h"), runs) is None


def test_only_the_run_that_started_last_owns_the_top_level_versions():
    runs = [_run(0, ["mujoco"]), _run(100, ["drake"])]
    manifest = {"runs": runs, "versions": {"git": {"commit": "abc", "dirty": False}},
                "parts": {"mujoco": {"versions": {"git": {"commit": "def", "dirty": False}}}}}
    assert backfill.recorded_versions(manifest, runs[1], "drake")["git"]["commit"] == "abc"
    assert backfill.recorded_versions(manifest, runs[0], "mujoco")["git"]["commit"] == "def"
    assert backfill.recorded_versions(manifest, runs[0], "drake") is None


def test_a_run_without_a_recorded_commit_gets_the_commit_whose_settings_match(tmp_path):
    head = _head()
    settings = scenario_settings(base_scenario("{}"))
    now = time.time() + 5
    rows = [_row("mujoco", now + 1, settings_hash(settings)),
            _row("drake", now + 1, "f" * 16, engine_version=None)]
    runs = [_run(now, ["mujoco", "drake"])]
    (tmp_path / "manifest.json").write_text(json.dumps({"runs": runs,
                                                        "versions": {"drake": "1.51.1"}}))
    with gzip.open(tmp_path / "episodes.jsonl.gz", "wt") as handle:
        handle.writelines(json.dumps(row) + "\n" for row in rows)

    counts = backfill.backfill(tmp_path, REPO)

    out, _ = backfill.read_folder_rows(tmp_path)
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert counts["rows"] == 2
    # The run started last owns the top-level versions, which name no commit: both inferred.
    assert out[0]["commit"] == head and out[0]["dirty"] is None
    assert out[0]["provenance"] == backfill.INFERRED
    # Settings that HEAD does not make: HEAD plus uncommitted changes.
    assert out[1]["commit"] == head and out[1]["dirty"] is True
    assert out[1]["engine_version"] == "1.51.1"
    assert out[0]["run_id"] == out[1]["run_id"] == manifest["runs"][0]["id"]
    assert manifest["settings"][settings_hash(settings)] == json.loads(json.dumps(settings))
    assert counts["settings_missing"] == ["f" * 16]
