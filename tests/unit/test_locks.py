"""The cache lock (protocols.transit._locked): exclusive, and it leaves no file behind."""

from __future__ import annotations

import threading
import time

from mechanopore.protocols.transit import _locked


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
