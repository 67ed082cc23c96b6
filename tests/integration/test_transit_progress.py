"""A transit's ``progress.json`` (the fraction the study's bar shows) is written at most once a
``PROGRESS_EVERY_S`` of wall time, not at every sample: its rename cost 2 % of a transit's wall
time when every sample wrote it. The first sample and the finished run always write it."""

from __future__ import annotations

import json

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

    def recording(out, fraction):
        written.append(fraction)
        real(out, fraction)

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
