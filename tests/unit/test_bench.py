"""The benchmark command's output (no timing is asserted: benchmarks are not tests)."""

from __future__ import annotations

import ctypes
import sys

import pytest


def _fake_engines(monkeypatch, bench, times=None, built=None):
    """``_warm_engine`` and ``_timed`` without an engine: each timing of a case takes the next
    value of ``times[case]`` (1.0 when not given); ``built`` collects (case, precision)."""
    times = times or {}

    class Fake:
        def __init__(self, case):
            self.case, self.k = case, 0

    def warm(case, threads, lx, ly, precision):
        if built is not None:
            built.append((case, precision))
        row = {"case": case, "precision": precision, "threads": threads, "N": 1}
        return Fake(f"{case}/{threads}"), row

    def timed(e, steps):
        seq = times.get(e.case, [1.0])
        e.k += 1
        return seq[(e.k - 1) % len(seq)]

    monkeypatch.setattr(bench, "_warm_engine", warm)
    monkeypatch.setattr(bench, "_timed", timed)


def test_bench_says_when_lammps_is_missing(monkeypatch, tmp_path):
    """Without a LAMMPS runner the bench says so on screen instead of dropping the ratio."""
    from rich.console import Console

    from mechanopore import bench

    monkeypatch.setattr(bench, "lammps_runner", lambda: None)
    _fake_engines(monkeypatch, bench)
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
    _fake_engines(monkeypatch, bench, built=calls)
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


def test_rounds_interleave_with_lammps_and_the_medians_are_compared(monkeypatch, tmp_path):
    """``--rounds 3``: LAMMPS first in each round, then every case once; the printed ns and
    the ratio are of the medians, the spread is (max − min) / median, and a spread above 10 %
    is said as a noisy host."""
    from rich.console import Console

    from mechanopore import bench

    order = []
    lammps_ns = iter([200.0, 260.0, 210.0])

    def fake_lammps(threads, steps):
        order.append("lammps")
        return {"threads": threads, "ns_per_particle_step": next(lammps_ns)}

    monkeypatch.setattr(bench, "time_lammps", fake_lammps)
    monkeypatch.setattr(bench, "lammps_runner", lambda: tmp_path)
    times = {"dpd/1": [40.0, 30.0, 31.0], "fdpd/1": [33.0], "fdpd-walls/1": [35.0, 36.0, 35.5]}
    _fake_engines(monkeypatch, bench, times)
    real = bench._timed

    def logged(e, steps):
        order.append(e.case)
        return real(e, steps)

    monkeypatch.setattr(bench, "_timed", logged)
    console = Console(file=(tmp_path / "out.txt").open("w"), width=300)
    assert bench.run_bench([1], 10, True, False, console, rounds=3) == 0
    console.file.close()
    text = (tmp_path / "out.txt").read_text()
    one = ["lammps", "dpd/1", "fdpd/1", "fdpd-walls/1"]
    assert order == one * 3
    # dpd: median 31 of (40, 30, 31), spread 10 / 31; LAMMPS median 210
    assert "case=dpd precision=mixed threads=1 N=1 ns_per_particle_step=31.0" in text
    assert "lammps_dpd_ns=210.0 speedup=6.77x spread=32%" in text
    assert "lammps style=dpd threads=1 ns_per_particle_step=210.0 rounds=3 spread=29%" in text
    assert "noisy host: the rounds of LAMMPS on 1 rank(s), dpd (mixed) on 1 thread(s)" in text
    # fdpd-walls spread by 1 / 35.5 only, fdpd not at all: neither is named
    assert "fdpd-walls (mixed)" not in text and "fdpd (mixed)" not in text


def test_a_lammps_failure_is_said_once_and_the_engine_still_timed(monkeypatch, tmp_path):
    from rich.console import Console

    from mechanopore import bench

    calls = []

    def failing(threads, steps):
        calls.append(threads)
        return {"error": "lmp: not found"}

    monkeypatch.setattr(bench, "time_lammps", failing)
    monkeypatch.setattr(bench, "lammps_runner", lambda: tmp_path)
    _fake_engines(monkeypatch, bench)
    console = Console(file=(tmp_path / "out.txt").open("w"), width=300)
    assert bench.run_bench([1], 10, True, False, console, rounds=3) == 0
    console.file.close()
    text = (tmp_path / "out.txt").read_text()
    assert calls == [1] and text.count("LAMMPS failed: lmp: not found") == 1
    assert "case=fdpd-walls precision=mixed threads=1 N=1 ns_per_particle_step=1.0" in text
    assert "speedup" not in text


def test_a_two_thread_speedup_two_cores_cannot_give_is_flagged():
    """A one-thread round slowed by the host made two threads look 2.79 times as fast (seen on
    2026-12-24): such a verdict is flagged, an ordinary one is not."""
    from mechanopore.bench import target_lines

    rows = [
        {"case": "dpd", "threads": 1, "ns_per_particle_step": 57.2},
        {"case": "dpd", "threads": 2, "ns_per_particle_step": 20.5},
        {"case": "fdpd-walls", "threads": 1, "ns_per_particle_step": 42.2},
        {"case": "fdpd-walls", "threads": 2, "ns_per_particle_step": 22.9},
    ]
    lines = target_lines(rows, [], [])
    dpd = next(line for line in lines if line.startswith("target dpd 2 threads"))
    walls = next(line for line in lines if line.startswith("target fdpd-walls 2 threads"))
    assert "2.79x, met (on an idle machine); above 2.1x" in dpd and "not to be trusted" in dpd
    assert walls.endswith("1.84x, met (on an idle machine)")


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
