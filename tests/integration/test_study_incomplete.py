"""A study run whose capsule does not reach its target is recorded "incomplete" (not failed,
not complete), named on screen, and makes ``mechanopore study`` exit with status 1 (issue 9:
"study --quick ends '6 runs, 0 failed' with exit status 0 while one run is incomplete").

The quick study's own runs all complete now, so the transits here are stand-ins that write
what a transit writes (the engine stamp, config.toml, summary.json) without running the engine,
and the study's executor runs them in this process (the study takes any executor)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from mechanopore.cli import app
from mechanopore.config import dump_config
from mechanopore.io.provenance import write_engine_stamp
from mechanopore.studies import paper
from mechanopore.studies.executors import Executor, execute_run

STUCK = "W3.2_s1"


class InlineExecutor(Executor):
    """Runs every task here, one after the other, through the executors' ``execute_run``."""

    name = "inline"

    def execute(self, tasks, *, on_result, on_running, interrupt):
        for task in tasks:
            on_running(1)
            on_result(task, execute_run(task))
        on_running(0)


def fake_transit(cfg, out_dir, *, seed, progress=False, flow_cache=None) -> dict[str, Any]:
    out = Path(out_dir)
    write_engine_stamp(out)
    dump_config(cfg, out / "config.toml")
    stuck = out.name == STUCK
    summary = {
        "status": "incomplete" if stuck else "complete",
        "seed": seed,
        "frames": 3,
        "warnings": ["the capsule did not reach x = 71.0 within 10 steps"] if stuck else [],
    }
    (out / "summary.json").write_text(json.dumps(summary))
    return summary


@pytest.fixture
def stand_ins(monkeypatch):
    monkeypatch.setattr("mechanopore.protocols.transit.run_transit", fake_transit)
    monkeypatch.setattr(paper, "LocalExecutor", lambda *a, **k: InlineExecutor())
    monkeypatch.setattr("mechanopore.report.build_report", lambda out: Path(out) / "report")


def test_an_incomplete_run_is_recorded_as_such(tmp_path, stand_ins):
    res = paper.run_study(tmp_path / "s", quick=True, progress=False, report=False)
    assert res["incomplete"] == [STUCK] and res["failed"] == [] and res["complete"] == 5
    runs = {r["name"]: r for r in json.loads((tmp_path / "s" / "study.json").read_text())["runs"]}
    assert runs[STUCK]["status"] == "incomplete"
    assert "did not reach x = 71.0" in runs[STUCK]["error"]
    assert all(r["status"] == "complete" for n, r in runs.items() if n != STUCK)
    assert json.loads((tmp_path / "s" / "study.json").read_text())["executor"] == "inline"


def test_the_cli_names_it_and_exits_1(tmp_path, stand_ins, monkeypatch):
    out = tmp_path / "s"
    result = CliRunner().invoke(app, ["study", "paper", "--quick", "--out", str(out)])
    assert result.exit_code == 1, result.stdout + result.stderr
    assert "6 runs, 5 complete, 1 incomplete, 0 failed" in result.stdout
    assert "incomplete runs" in result.stderr and STUCK in result.stderr
    # rerun: the complete runs are not redone, the incomplete one is tried again
    calls: list[str] = []

    def counting(cfg, out_dir, **kw):
        calls.append(Path(out_dir).name)
        return fake_transit(cfg, out_dir, **kw)

    monkeypatch.setattr("mechanopore.protocols.transit.run_transit", counting)
    again = CliRunner().invoke(app, ["study", "paper", "--quick", "--out", str(out)])
    assert again.exit_code == 1 and calls == [STUCK]


# ------------------------------------------------------------------ the sweeps' row store


def test_the_study_keeps_the_sweeps_rows(tmp_path, stand_ins):
    """Each run leaves a row in rows/ and results.csv, with the sweeps' columns (issue 9: "the
    paper study runs through the same executor and row store as sweeps")."""
    import pandas as pd

    from mechanopore.io.results import META_COLUMNS

    out = tmp_path / "s"
    paper.run_study(out, quick=True, progress=False, report=False)
    table = pd.read_csv(out / "results.csv")
    assert list(table.columns[: 2 + len(paper.PARAMETERS)]) == [
        "point",
        "run_id",
        *paper.PARAMETERS,
    ]
    assert set(META_COLUMNS) <= set(table.columns)
    assert len(table) == 6 and len(list((out / "rows").glob("*.json"))) == 6
    status = dict(zip(table["run_id"], table["status"], strict=True))
    assert status.pop(STUCK) == "incomplete" and set(status.values()) == {"complete"}
    # a point per (series, width, force); a complete run's summary scalars are its metrics
    assert table["point"].nunique() == 6
    assert (table.loc[table["status"] == "complete", "frames"] == 3).all()


def test_a_folder_made_before_rows_resumes_from_its_run_folders(tmp_path, stand_ins, monkeypatch):
    """A study folder without rows/ (made before the row store) gets the rows of its finished
    runs from their summaries: nothing complete is run again."""
    import shutil

    out = tmp_path / "s"
    paper.run_study(out, quick=True, progress=False, report=False)
    shutil.rmtree(out / "rows")
    (out / "results.csv").unlink()
    calls: list[str] = []

    def counting(cfg, out_dir, **kw):
        calls.append(Path(out_dir).name)
        return fake_transit(cfg, out_dir, **kw)

    monkeypatch.setattr("mechanopore.protocols.transit.run_transit", counting)
    res = paper.run_study(out, quick=True, progress=False, report=False)
    assert calls == [STUCK] and res["complete"] == 5
    assert len(list((out / "rows").glob("*.json"))) == 6


def test_rows_of_another_configuration_are_refused(tmp_path, stand_ins):
    """A complete row whose configuration hash is not the run's (the code's defaults changed)
    stops the study before anything runs, naming the run; the CLI says it in one line."""
    out = tmp_path / "s"
    paper.run_study(out, quick=True, progress=False, report=False)
    row_file = out / "rows" / "W4.8_s1.json"
    row = json.loads(row_file.read_text())
    row_file.write_text(json.dumps(row | {"config_hash": "0" * 16}))
    with pytest.raises(paper.StudyError, match="different configuration.*W4.8_s1"):
        paper.run_study(out, quick=True, progress=False, report=False)
    result = CliRunner().invoke(app, ["study", "paper", "--quick", "--out", str(out)])
    assert result.exit_code == 2 and "W4.8_s1" in result.stderr
    assert "Traceback" not in result.stdout + result.stderr


def test_a_complete_row_without_its_folder_is_run_again(tmp_path, stand_ins, monkeypatch):
    """The run folders hold what the report reads: a row that says complete while its folder
    is gone does not count, and the run is done again."""
    import shutil

    out = tmp_path / "s"
    paper.run_study(out, quick=True, progress=False, report=False)
    shutil.rmtree(out / "runs" / "W6.4_s1")
    calls: list[str] = []

    def counting(cfg, out_dir, **kw):
        calls.append(Path(out_dir).name)
        return fake_transit(cfg, out_dir, **kw)

    monkeypatch.setattr("mechanopore.protocols.transit.run_transit", counting)
    paper.run_study(out, quick=True, progress=False, report=False)
    assert sorted(calls) == sorted([STUCK, "W6.4_s1"])
