"""A transit stopped by SIGINT (as Ctrl-C or a scheduler's SIGTERM would) right between a step
and its sample, then resumed, records exactly the frames of one that never stopped (issue 9:
the sample at the interrupted step was lost). The signal only sets a flag; the driver stops
after every observer of the step ran, so the checkpoint holds that step's sample."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from mechanopore.config import parse_config
from mechanopore.observers import CAPSULE_SERIES, CapsuleSamples
from mechanopore.protocols import transit
from mechanopore.studies.paper import study_runs


def _cfg():
    run = [r for r in study_runs(quick=True, seeds=1) if r.series == "constriction"][0]
    data = dict(run.config)
    data["protocol"] = dict(data["protocol"], max_transit_steps=600)
    return parse_config(data)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_interrupted_transit_resumes_with_every_frame(tmp_path, monkeypatch, signum):
    cfg = _cfg()
    cache = tmp_path / "cache"
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN where the test runs in the background
    whole = transit.run_transit(cfg, tmp_path / "whole", seed=1, flow_cache=cache)
    real = CapsuleSamples.sample
    calls = {"n": 0}

    def interrupting(self, driver):
        calls["n"] += 1
        if calls["n"] == 12:  # the signal arrives after the 11th chunk, before its sample
            os.kill(os.getpid(), signum)
        return real(self, driver)

    monkeypatch.setattr(CapsuleSamples, "sample", interrupting)
    with pytest.raises(KeyboardInterrupt):
        transit.run_transit(cfg, tmp_path / "part", seed=1, flow_cache=cache)
    with np.load(tmp_path / "part" / "transit_checkpoint.npz") as z:
        assert len(z["step"]) == 12  # the sample of the step it stopped at is in
        assert int(z["step"][-1]) == 11 * cfg.protocol.sample_every
    monkeypatch.setattr(CapsuleSamples, "sample", real)
    # the handlers are put back: the signals are this process's again
    assert signal.getsignal(signal.SIGINT) is before
    resumed = transit.run_transit(cfg, tmp_path / "part", seed=1, flow_cache=cache)
    assert resumed["frames"] == whole["frames"] == 600 // cfg.protocol.sample_every + 1
    with (
        np.load(tmp_path / "whole" / "capsule.npz") as a,
        np.load(tmp_path / "part" / "capsule.npz") as b,
    ):
        for k in CAPSULE_SERIES:
            assert np.array_equal(a[k], b[k]), k
