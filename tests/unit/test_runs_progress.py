"""The one progress display of sweeps and studies (studies/progress.py): finished runs count
one each, running runs the fraction of their progress.json; unreadable files count zero."""

from __future__ import annotations

import json

from mechanopore.studies.progress import RunsProgress


def test_the_bar_counts_finished_runs_and_running_fractions(tmp_path):
    for name, text in (("b", json.dumps({"fraction": 0.25})), ("c", "{not json")):
        (tmp_path / name).mkdir()
        (tmp_path / name / "progress.json").write_text(text)
    bar = RunsProgress(True, "study", tmp_path, ["a", "b", "c", "d"], {"a": "complete"})
    with bar:
        bar.refresh(force=True)
        assert bar.p.tasks[0].completed == 1.25
        bar.finished("d", "failed")
        bar.set_running(1)
        task = bar.p.tasks[0]
        assert task.completed == 2.25
        assert task.fields["info"] == "1/4 done, running 1, failed 1"


def test_a_disabled_bar_does_nothing(tmp_path):
    bar = RunsProgress(False, "sweep", tmp_path, ["a"])
    with bar:
        bar.finished("a", "complete")
        bar.log("nothing is printed")
    assert not bar.enabled
