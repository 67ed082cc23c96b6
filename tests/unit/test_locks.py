"""The cache lock (protocols.transit._locked): exclusive, and it leaves no file behind; the
probe of another's lock (``_being_made``), and the order of a run's references it sets."""

from __future__ import annotations

import threading
import time

from mechanopore.config import parse_config
from mechanopore.io.layout import RunFolder
from mechanopore.protocols import transit
from mechanopore.protocols.transit import _being_made, _locked


def test_lock_is_exclusive_and_leaves_nothing(tmp_path):
    path = tmp_path / "cache" / ".flow_x.lock"
    inside, overlaps, rounds = [0], [0], 40

    def worker():
        for _ in range(rounds):
            with _locked(path):
                inside[0] += 1
                if inside[0] > 1:
                    overlaps[0] += 1
                time.sleep(0.001)
                inside[0] -= 1

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)
    assert overlaps[0] == 0
    assert not path.exists()
    assert list((tmp_path / "cache").iterdir()) == []


def test_the_probe_sees_a_lock_held_elsewhere_and_leaves_it(tmp_path):
    name = "quiescent_x"
    assert not _being_made(tmp_path, name)  # no lock file
    with _locked(tmp_path / f".{name}.lock"):
        # the holder's open file is another than the probe's: flock sets them apart
        assert _being_made(tmp_path, name)
        assert _being_made(tmp_path, name)  # the probe took nothing away
    assert not _being_made(tmp_path, name)
    assert list(tmp_path.iterdir()) == []


def _stub_references(monkeypatch, calls):
    def quiescent(cfg, cache, threads=1):
        calls.append("quiescent")
        return {"l0": 1.0}

    def flow(cfg, cache, threads=1, on_sample=None):
        calls.append("flow")
        fields = {f"field_{k}": 0.0 for k in ("x", "y", "density", "vx", "vy")}
        fields |= {f"field_{k}": 0.0 for k in ("temp_x", "temp_y", "spin", "temp_spin")}
        return fields | {"flux_history": [1.0, 1.0], "steady": True}

    monkeypatch.setattr(transit, "quiescent_reference", quiescent)
    monkeypatch.setattr(transit, "developed_flow", flow)


def test_a_run_develops_its_flow_first_while_another_makes_the_shared_reference(
    tmp_path, monkeypatch
):
    cfg = parse_config({})
    folder = RunFolder(tmp_path / "run")
    folder.root.mkdir()
    cache = tmp_path / "cache"
    calls: list[str] = []
    _stub_references(monkeypatch, calls)
    transit._references(cfg, folder, cache)
    assert calls == ["quiescent", "flow"]  # nobody else at work: the reference first
    calls.clear()
    with _locked(cache / f".{transit._quiescent_name(cfg)}.lock"):
        transit._references(cfg, folder, cache)
    assert calls == ["flow", "quiescent"]
    assert folder.quiescent.exists() and folder.flow_fields.exists()
