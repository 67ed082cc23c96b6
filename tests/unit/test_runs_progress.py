"""The one progress display of sweeps and studies (studies/progress.py): finished runs count
one each, running runs the fraction of their progress.json; unreadable files count zero."""

from __future__ import annotations

import json

import pytest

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


def test_the_bar_weighs_runs_by_their_expected_cost(tmp_path):
    """With weights (the expected costs), a finished run counts its weight and a running one
    its weight times its fraction; a run without a usable weight counts as the mean of the
    others. Counted alike, the study's longest runs, which go first, kept the bar low."""
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "progress.json").write_text(json.dumps({"fraction": 0.5}))
    weights = {"a": 3.0, "b": 1.0, "c": 2.0, "d": 0.0, "e": float("nan"), "other": 9.0}
    bar = RunsProgress(
        True, "study", tmp_path, ["a", "b", "c", "d", "e"], {"a": "complete"}, weights
    )
    with bar:
        bar.refresh(force=True)
        task = bar.p.tasks[0]
        # d and e count as the mean of 3, 1 and 2; "other" is not a run of this bar
        assert task.total == 3.0 + 1.0 + 2.0 + 2.0 + 2.0
        assert task.completed == 3.0 + 0.5
        bar.finished("c", "complete")
        assert bar.p.tasks[0].completed == 3.0 + 0.5 + 2.0


def test_a_run_in_its_development_counts_against_that_part_of_its_weight(tmp_path):
    """A run of weight 10 of which 4 are its flow's development: half its development done is
    2; a quarter of its transit done is 4 + 1.5 (the development then whole); a progress.json
    without a stage (another runner's, or an older transit's) counts as the transit's; a
    development part larger than the weight is cut to it."""
    runs = ["a", "b", "c", "d"]
    for name, info in (
        ("a", {"stage": "develop", "fraction": 0.5}),
        ("b", {"stage": "transit", "fraction": 0.25}),
        ("c", {"fraction": 0.25}),
        ("d", {"stage": "develop", "fraction": 1.0}),
    ):
        (tmp_path / name).mkdir()
        (tmp_path / name / "progress.json").write_text(json.dumps(info))
    weights = dict.fromkeys(runs, 10.0)
    develop = {"a": 4.0, "b": 4.0, "c": 4.0, "d": 25.0}
    bar = RunsProgress(True, "study", tmp_path, runs, None, weights, develop)
    with bar:
        bar.refresh(force=True)
        assert bar.p.tasks[0].completed == pytest.approx(2.0 + 5.5 + 5.5 + 10.0)
