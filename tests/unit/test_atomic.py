"""Grouped atomic writes (``mechanopore.io.atomic.atomic_write_group``): every file of a group
is written to its temporary file before the first rename, so an interrupt while writing leaves
all the old files, and a failure leaves no temporary file behind."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mechanopore.io import atomic


def test_group_is_staged_before_any_rename(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    paths = [tmp_path / "thermo.csv", tmp_path / "fields.npz", tmp_path / "checkpoint.npz"]
    for p in paths:
        p.write_bytes(b"old " + p.name.encode())
    seen: list[tuple[str, int]] = []
    real = os.replace

    def replace(src, dst):  # noqa: ANN001
        # at every rename, count the staged files still waiting: all three at the first
        seen.append((Path(dst).name, len(list(tmp_path.glob(".*.tmp")))))
        real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", replace)
    atomic.atomic_write_group([(p, b"new " + p.name.encode()) for p in paths])
    assert seen == [("thermo.csv", 3), ("fields.npz", 2), ("checkpoint.npz", 1)]
    assert [p.read_bytes() for p in paths] == [b"new " + p.name.encode() for p in paths]
    assert not list(tmp_path.glob(".*.tmp"))
    # the files get the mode an ordinary open() gives
    mask = os.umask(0)
    os.umask(mask)
    assert all(p.stat().st_mode & 0o777 == 0o666 & ~mask for p in paths)


def test_interrupt_while_staging_keeps_the_old_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
):
    paths = [tmp_path / "a.csv", tmp_path / "b.npz", tmp_path / "c.npz"]
    for p in paths:
        p.write_bytes(b"old")
    real = atomic._staged

    def staged(path, write):  # noqa: ANN001
        if Path(path).name == "c.npz":
            raise KeyboardInterrupt  # as a Ctrl-C while the last file is written
        return real(path, write)

    monkeypatch.setattr(atomic, "_staged", staged)
    with pytest.raises(KeyboardInterrupt):
        atomic.atomic_write_group([(p, b"new") for p in paths])
    assert [p.read_bytes() for p in paths] == [b"old"] * 3
    assert not list(tmp_path.glob(".*.tmp"))
