"""A transit's ``progress.json`` (the fraction the study's bar shows) is written at most once a
``PROGRESS_EVERY_S`` of wall time, not at every sample: its rename cost 2 % of a transit's wall
time when every sample wrote it. The first sample and the finished run always write it. The
flow's development writes it too, as its own stage, where the run makes the flow."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mechanopore.config import parse_config
from mechanopore.protocols import transit
from mechanopore.studies.paper import study_runs

STEPS = 600


def _cfg():
    run = [r for r in study_runs(quick=True, seeds=1) if r.series == "constriction"][0]
    data = dict(run.config)
    data["protocol"] = dict(data["protocol"], max_transit_steps=STEPS)
    return parse_config(data)


@pytest.mark.parametrize("every", [1e9, 0.0])
def test_progress_is_written_at_most_once_an_interval(tmp_path, monkeypatch, every):
    cfg = _cfg()
    real = transit._write_progress
    written: list[float] = []

    developing: list[float] = []

    def recording(out, fraction, stage="transit"):
        # the development's writes all come before the transit's
        assert stage == "transit" or not written
        (developing if stage == "develop" else written).append(fraction)
        real(out, fraction, stage)

    monkeypatch.setattr(transit, "_write_progress", recording)
    monkeypatch.setattr(transit, "PROGRESS_EVERY_S", every)
    s = transit.run_transit(cfg, tmp_path / "t", seed=1, flow_cache=tmp_path / "cache")
    frames = STEPS // cfg.protocol.sample_every + 1
    assert s["frames"] == frames
    # an interval longer than the run: the first sample's fraction and the finished run's 1.0;
    # no interval: every sample's, then 1.0
    assert len(written) == (2 if every else frames + 1), written
    assert written[0] == pytest.approx(0.0, abs=0.02) and written[-1] == 1.0
    assert json.loads((tmp_path / "t" / "progress.json").read_text())["fraction"] == 1.0
    # the development: the windows done of the most it may take, rising, each sample's when
    # there is no interval (its first sample's otherwise)
    p = cfg.protocol
    samples = max(1, p.develop_window // 100)
    with np.load(tmp_path / "t" / "flow_fields.npz") as z:
        windows = len(z["flux_history"])
    assert developing == sorted(developing) and 0 < developing[0] and developing[-1] <= 1.0
    if every:
        assert len(developing) == 1
    else:
        assert developing[0] == pytest.approx(1 / (samples * p.develop_max_windows))
        assert len(developing) == windows * samples
        assert developing[-1] == pytest.approx(windows / p.develop_max_windows)


def test_a_flow_from_the_cache_writes_no_development_progress(tmp_path, monkeypatch):
    cfg = _cfg()
    transit.run_transit(cfg, tmp_path / "a", seed=1, flow_cache=tmp_path / "cache")
    stages: list[str] = []
    real = transit._write_progress

    def recording(out, fraction, stage="transit"):
        stages.append(stage)
        real(out, fraction, stage)

    monkeypatch.setattr(transit, "_write_progress", recording)
    transit.run_transit(cfg, tmp_path / "b", seed=2, flow_cache=tmp_path / "cache")
    assert stages and set(stages) == {"transit"}
