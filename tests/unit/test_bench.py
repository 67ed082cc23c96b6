"""The benchmark command's output (no timing is asserted: benchmarks are not tests)."""

from __future__ import annotations

import ctypes
import sys

import pytest


def test_bench_says_when_lammps_is_missing(monkeypatch, tmp_path):
    """Without a LAMMPS runner the bench says so on screen instead of dropping the ratio."""
    from rich.console import Console

    from mechanopore import bench

    monkeypatch.setattr(bench, "lammps_runner", lambda: None)
    monkeypatch.setattr(bench, "time_engine", lambda *a, **k: {"N": 1, "ns_per_particle_step": 1.0})
    console = Console(file=(tmp_path / "out.txt").open("w"), width=200)
    assert bench.run_bench([1], 10, True, False, console) == 0
    console.file.close()
    text = (tmp_path / "out.txt").read_text()
    assert "LAMMPS not found" in text and "MECHANOPORE_LAMMPS_RUNNER" in text


def test_targets_are_judged_from_the_measured_rows():
    """Each of issue 11's targets the run measured gets one line with its value and verdict."""
    from mechanopore.bench import target_lines

    rows = [
        {"case": "dpd", "threads": 1, "ns_per_particle_step": 25.0, "speedup_vs_lammps_dpd": 8.4},
        {"case": "dpd", "threads": 2, "ns_per_particle_step": 15.0, "speedup_vs_lammps_dpd": 7.0},
        {"case": "fdpd-walls", "threads": 1, "ns_per_particle_step": 60.0},
    ]
    caps = [{"case": "capsule-permeable", "threads": 1, "ns_per_particle_step": 55.0}]
    sizes = [{"N": 9900, "bytes_per_particle": 480.0}, {"N": 997500, "bytes_per_particle": 184.0}]
    lines = target_lines(rows, caps, sizes)
    assert "target dpd >= 8x LAMMPS on 1 thread(s): 8.40x, met" in lines
    assert "target dpd >= 8x LAMMPS on 2 thread(s): 7.00x, NOT met" in lines
    assert any(
        line.startswith("target dpd 2 threads >= 1.8x 1 thread: 1.67x, NOT met") for line in lines
    )
    assert "target capsule transit step <= 50 ns on 1 thread: 55.0 ns, NOT met" in lines
    assert "target <= 200 B per particle at N = 997500: 184 B, met" in lines
    # with the engine's buffers measured, they are said beside the judged RSS growth
    sizes[-1]["buffer_bytes_per_particle"] = 181.0
    assert (
        "target <= 200 B per particle at N = 997500: 184 B, met "
        "(RSS growth; the engine's buffers 181 B)"
    ) in target_lines(rows, caps, sizes)
    # and the growth before the allocator handed back what the construction freed
    sizes[-1]["kept_bytes_per_particle"] = 233.0
    assert (
        "target <= 200 B per particle at N = 997500: 184 B, met (RSS growth; 233 B before the "
        "allocator handed back freed memory; the engine's buffers 181 B)"
    ) in target_lines(rows, caps, sizes)
    # nothing is said of what was not measured (no LAMMPS row for fdpd-walls, one thread count)
    assert not any("fdpd-walls >= 5x" in line or "fdpd-walls 2 threads" in line for line in lines)


def test_each_precision_is_timed_and_judged_apart(monkeypatch, tmp_path):
    """``--precision double,mixed``: every case runs in both, and a double row's target line says
    its precision (the rows in the default precision, mixed, keep the plain case name)."""
    from rich.console import Console

    from mechanopore import bench

    calls = []

    def fake(case, threads, steps, lx=300.0, ly=40.0, precision="mixed"):
        calls.append((case, precision))
        return {
            "case": case,
            "precision": precision,
            "threads": threads,
            "N": 1,
            "ns_per_particle_step": 1.0,
        }

    monkeypatch.setattr(bench, "time_engine", fake)
    console = Console(file=(tmp_path / "out.txt").open("w"), width=200)
    assert bench.run_bench([1], 10, False, False, console, precisions=("double", "mixed")) == 0
    console.file.close()
    assert calls == [(c, p) for c in ("dpd", "fdpd", "fdpd-walls") for p in ("double", "mixed")]
    assert "case=fdpd precision=mixed" in (tmp_path / "out.txt").read_text()
    rows = [
        {
            "case": "dpd",
            "precision": p,
            "threads": t,
            "ns_per_particle_step": ns,
            "speedup_vs_lammps_dpd": 27.0 / ns,
        }
        for p, t, ns in (("double", 1, 30.0), ("mixed", 1, 27.0), ("double", 2, 20.0))
    ]
    lines = bench.target_lines(rows, [], [])
    assert "target dpd (double) >= 8x LAMMPS on 1 thread(s): 0.90x, NOT met" in lines
    assert "target dpd >= 8x LAMMPS on 1 thread(s): 1.00x, NOT met" in lines
    assert any(
        line.startswith("target dpd (double) 2 threads >= 1.8x 1 thread: 1.50x") for line in lines
    )
    assert not any(line.startswith("target dpd 2 threads") for line in lines)


def test_the_bench_times_the_configuration_default_precision():
    """`mechanopore bench` with no --precision times the precision a run gets by default."""
    import inspect

    from mechanopore import bench, cli
    from mechanopore.config import parse_config

    default = parse_config({}).integrator.pair_precision
    assert bench.DEFAULT_PRECISION == default == "mixed"
    option = inspect.signature(cli.bench).parameters["precision"].default
    assert option.default == default


def test_the_size_boxes_get_a_whole_number_of_steps():
    """`mechanopore bench --sizes` once passed a float step count to the engine (a
    traceback): each box gets a whole number of steps, about the particle-steps of the
    smallest box, at least 20."""
    from mechanopore import bench

    for lx, ly in bench.SIZES:
        n = bench.size_steps(1000, lx, ly)
        assert isinstance(n, int) and n >= 20
    assert bench.size_steps(1000, 100.0, 33.0) == 1000
    assert bench.size_steps(1000, 1000.0, 33.0) == 100
    assert bench.size_steps(10, 2500.0, 133.0) == 20


def test_lammps_binary_follows_the_runners_folder_rule(monkeypatch, tmp_path):
    """``lammps_binary`` finds the ``lmp`` that run.sh installs under $LAMMPS_BENCH_HOME (else
    $XDG_CACHE_HOME/mechanopore-lammps), an explicit $MECHANOPORE_LAMMPS_BINARY first; and
    ``lammps_env`` puts that virtual environment's lib folder on LD_LIBRARY_PATH."""
    from mechanopore import bench

    monkeypatch.delenv("MECHANOPORE_LAMMPS_BINARY", raising=False)
    monkeypatch.delenv("LAMMPS_BENCH_HOME", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert bench.lammps_home() == tmp_path / "cache" / "mechanopore-lammps"
    assert bench.lammps_binary() is None
    monkeypatch.setenv("LAMMPS_BENCH_HOME", str(tmp_path / "home"))
    assert bench.lammps_home() == tmp_path / "home"
    lmp = tmp_path / "home" / "venv" / "lib" / "python3.11" / "site-packages" / "lammps" / "lmp"
    lmp.parent.mkdir(parents=True)
    lmp.write_text("#!/bin/sh\n")
    assert bench.lammps_binary() is None  # not executable
    lmp.chmod(0o755)
    assert bench.lammps_binary() == lmp
    monkeypatch.setenv("LD_LIBRARY_PATH", "/elsewhere")
    env = bench.lammps_env(lmp, threads=2)
    lib = (tmp_path / "home" / "venv" / "lib").resolve()
    assert env["LD_LIBRARY_PATH"] == f"{lib}:/elsewhere" and env["OMP_NUM_THREADS"] == "2"
    other = tmp_path / "bin" / "lmp"
    monkeypatch.setenv("MECHANOPORE_LAMMPS_BINARY", str(other))
    assert bench.lammps_binary() is None  # named but absent
    other.parent.mkdir()
    other.write_text("")
    assert bench.lammps_binary() == other
    assert bench.lammps_env(other)["LD_LIBRARY_PATH"] == "/elsewhere"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/status")
def test_release_freed_hands_back_what_the_allocator_kept():
    """Blocks freed below a live one stay resident until ``_release_freed`` (glibc's
    ``malloc_trim``) hands them back: 48 MB freed must come off the RSS, within 8 MB."""
    from mechanopore.bench import _release_freed, _rss_bytes

    libc = ctypes.CDLL(None)
    if not hasattr(libc, "malloc_trim"):
        pytest.skip("the C library has no malloc_trim")
    libc.malloc.restype = ctypes.c_void_p
    libc.malloc.argtypes = [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    size, count = 96 * 1024, 512  # below the allocator's mmap threshold: from its heap
    blocks = [libc.malloc(size) for _ in range(count)]
    for b in blocks:
        ctypes.memset(b, 1, size)
    keep = libc.malloc(size)  # a live block above them, so that the heap's top is not trimmed
    before = _rss_bytes()
    for b in blocks:
        libc.free(b)
    kept = _rss_bytes()
    assert _release_freed()
    after = _rss_bytes()
    libc.free(keep)
    freed = size * count
    assert before - kept < freed / 2, "the allocator handed the blocks back by itself"
    assert abs((kept - after) - freed) < 8 * 2**20, (before, kept, after)
