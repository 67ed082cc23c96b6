"""Integration tests of parameter sweeps (mechanopore.studies.sweep / executors, report.sweep).

Runs go through the fake runner of ``sweep_fake_runner.py`` (milliseconds per run, steered by a
``fake_control.json`` in the sweep folder), so the file tests the orchestration — local worker
processes, a real Dask scheduler and worker started here on 127.0.0.1, Ctrl-C and resume,
failures, config errors — and the statistics, not the physics. The bad sweep files live in
``tests/fixtures/sweeps/bad_*.toml``, each stating its expected error on its first line.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest
import tomli_w
from scipy import stats

from mechanopore.report.sweep import (
    aggregate,
    best_point,
    best_points,
    build_sweep_report,
    summary_rows,
    t_interval,
)
from mechanopore.studies.executors import (
    ExecutorError,
    Interrupt,
    RunTask,
    execute_run,
    make_executor,
    scalar_metrics,
)
from mechanopore.studies.sweep import (
    META_COLUMNS,
    SweepConfigError,
    SweepError,
    load_sweep,
    parse_sweep,
    run_sweep,
)

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
FIXTURES = REPO / "tests" / "fixtures" / "sweeps"
BASE = FIXTURES / "base_run.toml"
WIDTH = "channel.constriction_width"
FAKE = {
    "runner": "sweep_fake_runner:run",
    "loader": "sweep_fake_runner:load",
    "metrics": "sweep_fake_runner:metrics",
}

sys.path.insert(0, str(HERE))
import sweep_fake_runner  # noqa: E402

# ------------------------------------------------------------------------------------ helpers


def write_sweep(
    folder: Path, widths=(8, 12, 16), seeds=(1, 2), name: str = "sweep.toml", **extra: Any
) -> Path:
    data: dict[str, Any] = {"base": str(BASE), "seeds": list(seeds), **FAKE, **extra}
    data["parameters"] = {WIDTH: list(widths)}
    path = folder / name
    path.write_text(tomli_w.dumps(data))
    return path


def control(out: Path, **settings: Any) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "fake_control.json").write_text(json.dumps(settings))


def run_id(width: float, seed: int) -> str:
    return f"{WIDTH}={float(width)!r}_s{seed}"


def table_ids(out: Path) -> list[str]:
    return pd.read_csv(out / "results.csv")["run_id"].tolist()


def calls(out: Path, rid: str) -> list[int]:
    """PIDs of the fake runner's invocations for one run (one line per call)."""
    log = out / "runs" / rid / "calls.log"
    if not log.is_file():
        return []
    return [int(line.split()[0]) for line in log.read_text().splitlines() if line.strip()]


def alive(pid: int) -> bool:
    stat = Path(f"/proc/{pid}/stat")
    if stat.parent.parent.is_dir() and Path("/proc/self").exists():
        try:
            return stat.read_text().rsplit(")", 1)[1].split()[0] != "Z"
        except (FileNotFoundError, ProcessLookupError):
            return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def stop_group(proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 10.0) -> None:
    """Stop a process started with start_new_session=True and everything in its group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
            proc.wait(timeout=timeout)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=timeout)
    # the group may outlive its leader (a Dask nanny's worker process)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


# ---------------------------------------------------------------------- end to end, locally


def test_local_sweep_end_to_end(tmp_path):
    outputs = ["peak_max_strain", "integrated_pore_density", "peak_pore_density", "exit_shape"]
    sweep = write_sweep(tmp_path, outputs=outputs, max_strain=0.3)
    out = tmp_path / "out"
    control(out, sleep=0.3)
    result = run_sweep(sweep, out, jobs=2, progress=False)

    assert result.ok and not result.interrupted
    assert (result.total, result.complete, result.failed, result.skipped) == (6, 6, 0, 0)
    table = pd.read_csv(out / "results.csv")
    assert list(table.columns) == ["point", "run_id", WIDTH, *META_COLUMNS[2:], *outputs]
    assert table["run_id"].tolist() == [run_id(w, s) for w in (8, 12, 16) for s in (1, 2)]
    assert (table["status"] == "complete").all()
    for _, row in table.iterrows():
        expected = sweep_fake_runner.fake_metrics(row[WIDTH], row["seed"])
        for name in outputs[:-1]:
            assert row[name] == pytest.approx(expected[name])
        assert row["exit_shape"] == expected["exit_shape"]
        folder = out / "runs" / row["run_id"]
        summary = json.loads((folder / "summary.json").read_text())
        # one thread per run, RAYON_NUM_THREADS set in the worker, the run's seed in the config
        assert summary["threads"] == 1 and summary["rayon_threads"] == "1"
        assert summary["config_seed"] == row["seed"] and summary["progress"] is False
        assert summary["flow_cache"] == str(out.resolve() / "flow_cache")
        assert (out / "rows" / f"{row['run_id']}.json").is_file()
    pids = {pid for rid in table["run_id"] for pid in calls(out, rid)}
    assert 1 <= len(pids) <= 2 and os.getpid() not in pids  # in the 2 worker processes
    info = json.loads((out / "sweep.json").read_text())
    assert info["parameters"] == {WIDTH: [8.0, 12.0, 16.0]} and info["n_runs"] == 6

    # the rerun skips everything: no runner call
    again = run_sweep(sweep, out, jobs=2, progress=False)
    assert again.ok and again.skipped == 6
    assert all(len(calls(out, rid)) == 1 for rid in table["run_id"])

    # the report: one figure per numeric output, the conservative choice under max_strain = 0.3
    # (W = 12 has mean 0.245 but its 95 % upper bound 0.309 exceeds the limit -> W = 16)
    report = build_sweep_report(out)
    page = report.read_text()
    assert report == out / "report.html"
    assert page.count("data:image/png;base64,") == 3
    assert f"Best {WIDTH} = 16" in page
    summary = pd.read_csv(out / "summary.csv")
    assert summary[WIDTH].tolist() == [8.0, 12.0, 16.0]
    assert summary["n_complete"].tolist() == [2, 2, 2]
    assert (
        "Best channel.constriction_width = 12"
        in build_sweep_report(out, max_strain=0.35).read_text()
    )

    # a changed base config does not silently reuse the finished runs
    other = tmp_path / "base2.toml"
    other.write_text(BASE.read_text().replace("steps = 1000", "steps = 2000"))
    changed = write_sweep(tmp_path, name="changed.toml", outputs=outputs)
    changed.write_text(changed.read_text().replace(str(BASE), str(other)))
    with pytest.raises(SweepError, match="different configuration"):
        run_sweep(changed, out, jobs=1, progress=False)


def test_sweep_of_another_engine_version_is_not_resumed(tmp_path):
    from mechanopore import _core

    sweep = write_sweep(tmp_path, widths=(8, 12), seeds=(1,))
    out = tmp_path / "out"
    assert run_sweep(sweep, out, progress=False).ok
    table = pd.read_csv(out / "results.csv")
    assert (table["trajectory_version"] == _core.TRAJECTORY_VERSION).all()
    row_file = out / "rows" / f"{run_id(8, 1)}.json"
    row = json.loads(row_file.read_text())
    row["trajectory_version"] = _core.TRAJECTORY_VERSION
    row_file.write_text(json.dumps(row))
    assert run_sweep(sweep, out, progress=False).skipped == 2
    row.pop("trajectory_version")  # a row from before the field: version 1, another engine
    row_file.write_text(json.dumps(row))
    assert _core.TRAJECTORY_VERSION != 1
    with pytest.raises(SweepError, match=r"trajectory version\(s\) \[1\]"):
        run_sweep(sweep, out, progress=False)
    row["trajectory_version"] = 99
    row_file.write_text(json.dumps(row))
    with pytest.raises(SweepError, match=r"trajectory version\(s\) \[99\]"):
        run_sweep(sweep, out, progress=False)


# ------------------------------------------------------------------------------------ reuse


def test_reuse_copies_identical_runs_and_computes_the_rest(tmp_path):
    first = tmp_path / "first"
    run_sweep(write_sweep(tmp_path, widths=(8, 12), seeds=(1, 2)), first, progress=False)
    (first / "flow_cache").mkdir(exist_ok=True)
    np.savez(first / "flow_cache" / "flow_0123456789abcdef.npz", x=np.arange(3.0))
    np.savez(first / "runs" / run_id(8, 1) / "flow_fields.npz", x=np.arange(3.0))  # not cache

    # a wider sweep with a new width and a new seed: every run of the first sweep that it
    # contains is copied, the others are computed
    wider = write_sweep(tmp_path, name="wider.toml", widths=(8, 12, 16), seeds=(1, 2, 3))
    with pytest.raises(SweepError, match="not a folder"):
        run_sweep(wider, tmp_path / "third", progress=False, reuse=[tmp_path / "nowhere"])
    out = tmp_path / "second"
    result = run_sweep(wider, out, progress=False, reuse=[first])
    reused = [run_id(w, s) for w in (8, 12) for s in (1, 2)]
    assert result.ok and sorted(result.reused) == sorted(reused)
    for rid in reused:
        folder = out / "runs" / rid
        assert json.loads((folder / "reused_from.json").read_text())["source"] == str(
            (first / "runs" / rid).resolve()
        )
        # copied, not recomputed: the log holds the first sweep's call and the quick return
        assert len(calls(out, rid)) == 2 and calls(out, rid)[0] == calls(first, rid)[0]
    for rid in (run_id(16, 1), run_id(8, 3)):
        assert not (out / "runs" / rid / "reused_from.json").exists()
        assert len(calls(out, rid)) == 1
    # the copied runs were submitted first (they only need their rows)
    started = {
        rid: float((out / "runs" / rid / "calls.log").read_text().splitlines()[-1].split()[1])
        for rid in table_ids(out)
    }
    assert set(sorted(started, key=started.get)[: len(reused)]) == set(reused)
    table = pd.read_csv(out / "results.csv")
    for _, row in table.iterrows():
        expected = sweep_fake_runner.fake_metrics(row[WIDTH], row["seed"])
        assert row["peak_max_strain"] == pytest.approx(expected["peak_max_strain"])
    assert (out / "flow_cache" / "flow_0123456789abcdef.npz").is_file()
    assert not (out / "flow_cache" / "flow_fields.npz").exists()


def test_runs_start_seed_by_seed(tmp_path):
    # every width once before any width twice (a stopped sweep spans all widths); the table
    # keeps point order
    out = tmp_path / "out"
    run_sweep(write_sweep(tmp_path), out, jobs=1, progress=False)
    started = {}
    for w in (8, 12, 16):
        for s in (1, 2):
            line = (out / "runs" / run_id(w, s) / "calls.log").read_text().split()
            started[run_id(w, s)] = float(line[1])
    assert sorted(started, key=started.get) == [run_id(w, s) for s in (1, 2) for w in (8, 12, 16)]
    table = pd.read_csv(out / "results.csv")
    assert table["run_id"].tolist() == [run_id(w, s) for w in (8, 12, 16) for s in (1, 2)]


def test_reuse_never_matches_another_seed_or_setting(tmp_path):
    from mechanopore.config import dump_config, load_config
    from mechanopore.io.provenance import write_engine_stamp
    from mechanopore.studies.reuse import index_complete_runs, reuse_runs

    cfg = load_config(BASE).with_overrides(seed=1)
    done = tmp_path / "done" / "r"
    done.mkdir(parents=True)
    write_engine_stamp(done)
    dump_config(cfg, done / "config.toml")
    (done / "summary.json").write_text(json.dumps({"status": "complete"}))
    unfinished = tmp_path / "done" / "u"
    unfinished.mkdir()
    dump_config(cfg.with_overrides(seed=5), unfinished / "config.toml")
    (unfinished / "summary.json").write_text(json.dumps({"status": "incomplete"}))
    assert list(index_complete_runs([tmp_path / "done"]).values()) == [done.resolve()]
    # a complete run of another engine trajectory version is not the same run
    other_engine = tmp_path / "done" / "v"
    other_engine.mkdir()
    dump_config(cfg.with_overrides(seed=9), other_engine / "config.toml")
    (other_engine / "summary.json").write_text(json.dumps({"status": "complete"}))
    (other_engine / "engine.json").write_text(json.dumps({"trajectory_version": 99}))
    assert list(index_complete_runs([tmp_path / "done"]).values()) == [done.resolve()]

    data = cfg.model_dump(mode="json", by_alias=True)
    threads = json.loads(json.dumps(data))
    threads["run"]["threads"] = 7  # the thread count never changes a trajectory
    other_seed = json.loads(json.dumps(data))
    other_seed["run"]["seed"] = 2
    other_field = json.loads(json.dumps(data))
    other_field["flow"]["body_force"] = 0.07
    unfinished_seed = json.loads(json.dumps(data))
    unfinished_seed["run"]["seed"] = 5
    tasks = [
        (name, d, tmp_path / "new" / name)
        for name, d in [
            ("threads", threads),
            ("seed", other_seed),
            ("field", other_field),
            ("unfinished", unfinished_seed),
        ]
    ]
    copied = reuse_runs(tasks, [tmp_path / "done"])
    assert copied == {"threads": done.resolve()}
    assert (tmp_path / "new" / "threads" / "config.toml").is_file()
    assert not (tmp_path / "new" / "seed").exists()
    with pytest.raises(FileNotFoundError, match="not a folder"):
        index_complete_runs([tmp_path / "missing"])


# -------------------------------------------------------------------------------- failures


def test_failing_run_is_recorded_and_the_rest_complete(tmp_path):
    sweep = write_sweep(tmp_path)
    out = tmp_path / "out"
    control(out, fail_widths=[12.0])
    result = run_sweep(sweep, out, jobs=2, progress=False)
    assert (result.complete, result.failed, result.not_run) == (4, 2, 0)
    assert not result.ok and not result.interrupted
    table = pd.read_csv(out / "results.csv").fillna({"error": ""})
    bad = table.loc[table[WIDTH] == 12.0]
    assert (bad["status"] == "failed").all()
    for message in bad["error"]:
        assert message == "runner failed: RuntimeError: fake failure at W = 12"
    assert (table.loc[table[WIDTH] != 12.0, "status"] == "complete").all()
    assert bad["peak_max_strain"].isna().all()
    trace = (out / "runs" / run_id(12, 1) / "sweep_error.txt").read_text()
    assert "Traceback" in trace and "fake failure" in trace
    assert result.failures()["run_id"].tolist() == [run_id(12, 1), run_id(12, 2)]

    page = build_sweep_report(out).read_text()
    assert "Runs that did not complete" in page and "fake failure at W = 12" in page
    summary = pd.read_csv(out / "summary.csv")
    assert summary.loc[summary[WIDTH] == 12.0, "note"].item() == "no complete runs"

    # a rerun retries only the failed runs
    control(out)
    again = run_sweep(sweep, out, jobs=2, progress=False)
    assert again.ok and again.skipped == 4
    assert len(calls(out, run_id(8, 1))) == 1 and len(calls(out, run_id(12, 1))) == 2


def _fake_task(tmp_path, metrics: str) -> RunTask:
    """A task of the fake runner in ``tmp_path/x`` whose metrics function is ``metrics``."""
    from mechanopore.config import load_config

    return RunTask(
        run_id="x",
        folder=str(tmp_path / "x"),
        seed=1,
        config=load_config(BASE).model_dump(by_alias=True),
        runner="sweep_fake_runner:run",
        loader="sweep_fake_runner:load",
        metrics=f"sweep_fake_runner:{metrics}",
    )


def test_execute_run_never_raises(tmp_path):
    task = _fake_task(tmp_path, "no_such_function")
    outcome = execute_run(task)
    assert outcome["status"] == "failed"
    assert outcome["error"].startswith("metrics failed: ValueError: module 'sweep_fake_runner'")
    bad_config = execute_run(
        RunTask(**{**task.__dict__, "config": {"channel": {"kind": "round"}}, "run_id": "y"})
    )
    assert bad_config["status"] == "failed" and "channel.kind" in bad_config["error"]
    # an incomplete transit is an "incomplete" row whose error says why (the summary's
    # warnings), as in the paper study
    stuck = execute_run(
        RunTask(**{**task.__dict__, "runner": "sweep_fake_runner:run_incomplete", "run_id": "z"})
    )
    assert stuck["status"] == "incomplete"
    assert stuck["error"] == "status 'incomplete': the capsule did not reach x = 265.0"
    # the metrics layout of analysis.transit: scalars nested under "scalars"
    metrics = {"scalars": {"rho_peak": np.float64(3.0), "shape_exit": "egg"}, "arr": np.ones(3)}
    assert scalar_metrics(metrics) == {"rho_peak": 3.0, "shape_exit": "egg"}


def test_a_ctrl_c_after_a_complete_run_keeps_it_complete(tmp_path):
    """A SIGINT while a finished run's metrics are taken, or between its summary and the
    runner's return, leaves it complete with its metrics, as its folder says (it used to be
    recorded as interrupted: a fresh clone's test_interrupt_stops_the_study caught it)."""
    task = _fake_task(tmp_path, "metrics_with_sigint")
    during_metrics = execute_run(task)
    assert during_metrics["status"] == "complete", during_metrics["error"]
    assert during_metrics["metrics"]
    after_summary = execute_run(
        RunTask(
            **{
                **task.__dict__,
                "runner": "sweep_fake_runner:run_then_sigint",
                "metrics": "sweep_fake_runner:metrics",
                "run_id": "y",
                "folder": str(tmp_path / "y"),
            }
        )
    )
    assert after_summary["status"] == "complete", after_summary["error"]
    assert after_summary["metrics"] == during_metrics["metrics"]
    # a SIGINT before the run finished still interrupts it
    unfinished = execute_run(
        RunTask(
            **{
                **task.__dict__,
                "runner": "sweep_fake_runner:run_incomplete_then_sigint",
                "run_id": "z",
                "folder": str(tmp_path / "z"),
            }
        )
    )
    assert unfinished["status"] == "interrupted"
    assert unfinished["error"] == "interrupted (SIGINT) during the runner"


# ------------------------------------------------------------------------ interrupt, resume

_DRIVER = """
import json, sys
sys.path.insert(0, {here!r})
from mechanopore.studies.sweep import run_sweep

if __name__ == "__main__":
    r = run_sweep(sys.argv[1], sys.argv[2], jobs=2, progress=False)
    print(json.dumps({{"interrupted": r.interrupted, "complete": r.complete,
                       "interrupted_runs": r.interrupted_runs, "not_run": r.not_run}}))
"""


def test_interrupted_sweep_resumes_without_redoing_finished_runs(tmp_path):
    widths = (8, 10, 12, 14)
    sweep = write_sweep(tmp_path, widths=widths)
    out = tmp_path / "out"
    control(out, sleep=0.5)
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER.format(here=str(HERE)))
    proc = subprocess.Popen(
        [sys.executable, str(driver), str(sweep), str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            rows = list((out / "rows").glob("*.json"))
            if sum(json.loads(p.read_text())["status"] == "complete" for p in rows) >= 2:
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        stdout, stderr = proc.communicate(timeout=30)
    finally:
        stop_group(proc, signal.SIGKILL)
    assert proc.returncode == 0, stderr
    first = json.loads(stdout.strip().splitlines()[-1])
    assert first["interrupted"] is True
    assert 2 <= first["complete"] < 8 and first["not_run"] >= 1
    table = pd.read_csv(out / "results.csv")
    assert len(table) == 8 - first["not_run"]  # every finished run has its row
    assert set(table["status"]) <= {"complete", "interrupted"}
    done_before = set(table.loc[table["status"] == "complete", "run_id"])
    stopped = set(table.loc[table["status"] == "interrupted", "run_id"])
    assert len(done_before) == first["complete"] and len(stopped) == first["interrupted_runs"]
    # the worker processes are gone with the coordinator
    workers = {pid for w in widths for s in (1, 2) for pid in calls(out, run_id(w, s))}
    deadline = time.monotonic() + 5
    while any(alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(alive(p) for p in workers)

    control(out)
    result = run_sweep(sweep, out, jobs=2, progress=False)
    assert result.ok and result.skipped == len(done_before) and not result.interrupted
    for w in widths:
        for s in (1, 2):
            rid = run_id(w, s)
            n_calls = len(calls(out, rid))
            assert n_calls == (2 if rid in stopped else 1), rid
    assert (pd.read_csv(out / "results.csv")["status"] == "complete").all()


def test_stop_request_before_start_runs_nothing(tmp_path):
    sweep = write_sweep(tmp_path)
    interrupt = Interrupt()
    interrupt.request()
    result = run_sweep(sweep, tmp_path / "out", progress=False, interrupt=interrupt)
    assert result.interrupted and result.not_run == 6 and result.complete == 0


# ------------------------------------------------------------------------------------ Dask


@pytest.fixture
def dask_scheduler(tmp_path):
    """A Dask scheduler and one single-threaded worker on 127.0.0.1 (subprocesses)."""
    pytest.importorskip("distributed")
    dask = Path(sys.executable).parent / "dask"
    if not dask.exists():
        pytest.skip(f"no dask entry point next to {sys.executable}")
    from distributed import Client

    folder = tmp_path / "dask"
    folder.mkdir()
    scheduler_file = folder / "scheduler.json"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), env.get("PYTHONPATH")) if p)
    procs: list[subprocess.Popen] = []

    def start(args: list[str], log: str) -> subprocess.Popen:
        with open(folder / log, "w") as fh:
            proc = subprocess.Popen(
                [str(dask), *args],
                stdout=fh,
                stderr=subprocess.STDOUT,
                cwd=folder,
                env=env,
                start_new_session=True,
            )
        procs.append(proc)
        return proc

    try:
        sched = start(
            [
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--scheduler-file",
                str(scheduler_file),
                "--no-dashboard",
            ],
            "scheduler.log",
        )
        deadline = time.monotonic() + 30
        address = None
        while address is None and time.monotonic() < deadline:
            assert sched.poll() is None, (folder / "scheduler.log").read_text()
            try:
                address = json.loads(scheduler_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        assert address, "the scheduler wrote no scheduler file"
        start(
            [
                "worker",
                "--scheduler-file",
                str(scheduler_file),
                "--nworkers",
                "1",
                "--nthreads",
                "1",
                "--no-dashboard",
                "--local-directory",
                str(folder / "worker-space"),
            ],
            "worker.log",
        )
        with Client(address, timeout=30, set_as_default=False) as client:
            client.wait_for_workers(1, timeout=30)
        yield address
    finally:
        for proc in reversed(procs):
            stop_group(proc)


def test_dask_sweep(tmp_path, dask_scheduler):
    sweep = write_sweep(tmp_path, widths=(8, 16))
    out = tmp_path / "out"
    result = run_sweep(sweep, out, scheduler=dask_scheduler, progress=False)
    assert result.ok and result.complete == 4, result.table[["run_id", "error"]]
    assert result.executor == f"dask: {dask_scheduler}"
    table = pd.read_csv(out / "results.csv")
    assert (table["status"] == "complete").all()
    for rid in table["run_id"]:
        summary = json.loads((out / "runs" / rid / "summary.json").read_text())
        assert summary["threads"] == 1 and summary["rayon_threads"] == "1"
        assert summary["pid"] != os.getpid()
    again = run_sweep(sweep, out, scheduler=dask_scheduler, progress=False)
    assert again.skipped == 4

    # a stop request (Ctrl-C) cancels the queued runs and keeps the finished ones
    sweep = write_sweep(tmp_path, widths=(6, 8, 10, 12, 14, 16), seeds=(1,), name="slow.toml")
    out = tmp_path / "slow"
    control(out, sleep=0.4)
    interrupt = Interrupt()
    quit_watching = threading.Event()

    def press_ctrl_c_after_the_first_row() -> None:
        while not quit_watching.wait(0.02):
            if any((out / "rows").glob("*.json")):
                interrupt.request()
                return

    watcher = threading.Thread(target=press_ctrl_c_after_the_first_row, daemon=True)
    watcher.start()
    try:
        stopped = run_sweep(
            sweep, out, scheduler=dask_scheduler, progress=False, interrupt=interrupt
        )
    finally:
        quit_watching.set()
        watcher.join()
    assert stopped.interrupted and stopped.complete >= 1 and stopped.not_run >= 1
    assert (stopped.table["status"] == "complete").all()
    resumed = run_sweep(sweep, out, scheduler=dask_scheduler, progress=False)
    assert resumed.ok and resumed.skipped == stopped.complete


def test_executor_options():
    with pytest.raises(ExecutorError, match="not both"):
        make_executor(scheduler="tcp://127.0.0.1:1", cluster="slurm")
    with pytest.raises(ExecutorError, match="jobs must be an integer >= 1"):
        make_executor(jobs=0)
    with pytest.raises(ExecutorError, match="unknown cluster kind 'kubernetes'"):
        make_executor(cluster="kubernetes")
    try:
        import dask_jobqueue  # noqa: F401
    except ImportError:
        with pytest.raises(ExecutorError, match="pip install dask-jobqueue"):
            make_executor(cluster="slurm", jobs=2)


# ---------------------------------------------------------------------------- sweep files


def _bad_fixtures() -> list[Path]:
    return sorted(FIXTURES.glob("bad_*.toml"))


@pytest.mark.parametrize("path", _bad_fixtures(), ids=lambda p: p.stem)
def test_bad_sweep_files_give_named_errors(path):
    expected = path.read_text().splitlines()[0].removeprefix("# expect: ")
    with pytest.raises(SweepConfigError) as info:
        load_sweep(path, check_callables=path.stem == "bad_runner")
    assert expected in str(info.value)


def test_bad_fixtures_cover_the_required_errors():
    names = {p.stem for p in _bad_fixtures()}
    assert {"bad_unknown_field", "bad_empty_grid", "bad_empty_values", "bad_empty_seeds"} <= names
    assert (
        "did you mean channel.constriction_width?"
        in (FIXTURES / "bad_unknown_field.toml").read_text()
    )


def test_good_sweep_file():
    sweep = load_sweep(FIXTURES / "good_width.toml")
    assert [p.values for p in sweep.points] == [{WIDTH: 8.0}, {WIDTH: 12.0}, {WIDTH: 16.0}]
    assert [r.run_id for r in sweep.runs][:2] == [run_id(8, 1), run_id(8, 2)]
    assert [p.config.channel.constriction_width for p in sweep.points] == [8.0, 12.0, 16.0]
    assert sweep.base_path == BASE and sweep.config.max_strain == 0.3


def test_zip_and_grid_modes(tmp_path):
    data = {
        "base": str(BASE),
        "seeds": [3],
        **FAKE,
        "parameters": {
            "channel": {"constriction_width": [8.0, 12.0]},
            "flow.body_force": [0.04, 0.06],
        },
    }
    grid = parse_sweep(data)
    assert len(grid.points) == 4
    zipped = parse_sweep({**data, "mode": "zip"})
    assert [p.slug for p in zipped.points] == [
        f"{WIDTH}=8.0__flow.body_force=0.04",
        f"{WIDTH}=12.0__flow.body_force=0.06",
    ]
    assert zipped.points[1].config.flow.body_force == 0.06
    assert zipped.runs[1].run_id == f"{WIDTH}=12.0__flow.body_force=0.06_s3"
    assert zipped.points[0].label == f"{WIDTH}=8.0, flow.body_force=0.04"


def test_zip_report_draws_one_curve_along_the_zipped_parameters(tmp_path, monkeypatch):
    from mechanopore.report import sweep as sweep_report

    drawn = []
    real = sweep_report._metric_figure
    monkeypatch.setattr(
        sweep_report,
        "_metric_figure",
        lambda *a, **k: drawn.append((a[4], a[9] if len(a) > 9 else None)) or real(*a, **k),
    )
    force = "flow.body_force"
    for mode in ("zip", "grid"):
        data = {"base": str(BASE), "seeds": [1, 2], "mode": mode, **FAKE}
        data["parameters"] = {WIDTH: [8.0, 12.0], force: [0.04, 0.06]}
        sweep = tmp_path / f"{mode}.toml"
        sweep.write_text(tomli_w.dumps(data))
        out = tmp_path / mode
        assert run_sweep(sweep, out, progress=False).ok
        drawn.clear()
        page = build_sweep_report(out, max_strain=1.0).read_text()
        others, xlabel = drawn[0]
        if mode == "zip":  # W and f move together: one series, the label names both
            assert others == [] and xlabel == f"{WIDTH} (with {force})"
            assert "each combination" not in page
        else:  # a curve per body force, and the best width for each
            assert others == [force] and xlabel == WIDTH
            assert "each combination" in page


def test_example_sweep_width():
    path = REPO / "examples" / "sweep_width.toml"
    if not (REPO / "examples" / "transit_w12.toml").is_file():
        pytest.skip("examples/transit_w12.toml is not there yet")
    sweep = load_sweep(path, check_callables=False)
    assert [p.values[WIDTH] for p in sweep.points] == [6.0, 8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0]
    assert sweep.seeds == [1, 2, 3] and len(sweep.runs) == 24
    assert sweep.base_path == REPO / "examples" / "transit_w12.toml"


# ----------------------------------------------------------------------------- statistics


def _known_table() -> pd.DataFrame:
    nan = math.nan
    return pd.DataFrame(
        {
            "run_id": [f"r{i}" for i in range(7)],
            WIDTH: [8.0, 8.0, 8.0, 12.0, 12.0, 12.0, 16.0],
            "seed": [1, 2, 3, 1, 2, 3, 1],
            "status": ["complete"] * 5 + ["failed", "complete"],
            "error": [""] * 5 + ["boom", ""],
            "peak_max_strain": [0.10, 0.14, 0.12, 0.20, 0.26, nan, 0.30],
            "integrated_pore_density": [1.0, 2.0, 4.0, 3.0, 3.5, nan, 5.0],
            "exit_shape": ["bullet", "bullet", "egg", "ellipse", "ellipse", None, "ellipse"],
        }
    )


def test_aggregate_confidence_intervals_match_scipy():
    raw = _known_table()
    agg = aggregate(raw)
    assert agg[WIDTH].tolist() == [8.0, 12.0, 16.0]
    assert agg["n_runs"].tolist() == [3, 3, 1]
    assert agg["n_complete"].tolist() == [3, 2, 1]
    assert agg["n_failed"].tolist() == [0, 1, 0]
    assert agg["note"].tolist() == ["", "", "1 seed: no CI"]
    for i, values in enumerate(([1.0, 2.0, 4.0], [3.0, 3.5])):
        x = np.asarray(values)
        low, high = stats.t.interval(0.95, len(x) - 1, loc=x.mean(), scale=stats.sem(x))
        row = agg.iloc[i]
        assert row["integrated_pore_density.mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert row["integrated_pore_density.std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
        assert row["integrated_pore_density.ci_low"] == pytest.approx(low, rel=1e-12)
        assert row["integrated_pore_density.ci_high"] == pytest.approx(high, rel=1e-12)
        assert row["integrated_pore_density.n"] == len(x)
    # hand check of W = 8: t_{0.975, 2} = 4.302653, s = 1.527525, n = 3
    assert agg.loc[0, "integrated_pore_density.ci_half"] == pytest.approx(
        4.302653 * 1.527525 / math.sqrt(3), rel=1e-6
    )
    single = agg.iloc[2]
    assert single["integrated_pore_density.mean"] == 5.0
    assert math.isnan(single["integrated_pore_density.ci_low"])
    assert math.isnan(single["integrated_pore_density.std"])
    assert agg.loc[0, "exit_shape.mode"] == "bullet"
    assert agg.loc[0, "exit_shape.agreement"] == pytest.approx(2 / 3)
    # another level
    x = np.array([0.10, 0.14, 0.12])
    low90, _ = stats.t.interval(0.90, 2, loc=x.mean(), scale=stats.sem(x))
    assert aggregate(raw, confidence=0.90).loc[0, "peak_max_strain.ci_low"] == pytest.approx(low90)
    assert t_interval([])["n"] == 0 and math.isnan(t_interval([])["mean"])


def test_summary_rows_give_mean_and_ci_half_width():
    agg = aggregate(_known_table())
    headers, rows = summary_rows(agg, params=[WIDTH])
    assert headers == [WIDTH, "runs", "peak_max_strain", "integrated_pore_density", "exit_shape"]
    half = agg.loc[0, "integrated_pore_density.ci_half"]  # 3.795 (t = 4.30, s = 1.53, n = 3)
    assert rows[0][:2] == ["8.0", "3/3"]
    assert rows[0][3] == f"2.333 ± {half:.2g}" == "2.333 ± 3.8"
    assert rows[0][4] == "bullet (67%)"
    assert rows[1][1] == "2/3"  # the failed seed is counted, not averaged
    assert rows[2][3] == "5"  # one seed: no interval
    only = summary_rows(agg, params=[WIDTH], outputs=["exit_shape"])
    assert only[0] == [WIDTH, "runs", "exit_shape"]


def test_cli_sweep_prints_the_table(tmp_path):
    sweep = write_sweep(tmp_path, outputs=["peak_max_strain", "exit_shape"])
    env = dict(os.environ, COLUMNS="160")
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(HERE), env.get("PYTHONPATH")) if p)
    cmd = [sys.executable, "-m", "mechanopore.cli", "sweep", str(sweep), "--out"]
    done = subprocess.run(
        [*cmd, str(tmp_path / "out"), "--no-progress"],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    assert "mean ± 95 % CI over seeds" in done.stdout
    agg = aggregate(pd.read_csv(tmp_path / "out" / "results.csv"))
    for (_, row), width in zip(agg.iterrows(), (8, 12, 16), strict=True):
        mean, half = row["peak_max_strain.mean"], row["peak_max_strain.ci_half"]
        assert f"{mean:.4g} ± {half:.2g}" in done.stdout, (width, done.stdout)
    assert "summary.csv" in done.stdout and "DataFrame" not in done.stdout


def _design_table() -> pd.DataFrame:
    """W = 8 has the most pores but strains too much; W = 10 is within the limit on average
    but not at its 95 % upper bound; W = 12 is safely within; W = 14 is safe but poor."""
    strains = {
        8: [0.29, 0.30, 0.31],
        10: [0.16, 0.22, 0.28],
        12: [0.19, 0.20, 0.21],
        14: [0.15] * 3,
    }
    density = {8: 120.0, 10: 110.0, 12: 100.0, 14: 80.0}
    rows = []
    for w, values in strains.items():
        for seed, eps in enumerate(values, start=1):
            rows.append(
                {
                    WIDTH: float(w),
                    "seed": seed,
                    "status": "complete",
                    "peak_max_strain": eps,
                    "integrated_pore_density": density[w] + seed,
                    "peak_pore_density": density[w] / 2,
                }
            )
    return pd.DataFrame(rows)


def test_best_point_respects_the_strain_limit():
    raw = _design_table()
    best = best_point(raw, WIDTH, 0.25)
    assert best is not None and best.value == 12.0 and best.bound == "ci_high"
    assert best.strain_bound <= 0.25 and best.n_feasible == 2 and best.n_points == 4
    assert best.objective == "integrated_pore_density"
    assert best.objective_mean == pytest.approx(102.0)
    mean_only = best_point(raw, WIDTH, 0.25, conservative=False)
    assert mean_only.value == 10.0 and mean_only.bound == "mean"
    assert best_point(raw, WIDTH, None).value == 8.0
    assert best_point(raw, WIDTH, 0.1) is None
    fallback = best_point(raw.drop(columns="integrated_pore_density"), WIDTH, 0.25)
    assert (
        fallback.objective == "peak_pore_density" and "maximised peak_pore_density" in fallback.note
    )

    # against brute force over a range of limits
    agg = aggregate(raw)
    for limit in np.linspace(0.12, 0.40, 29):
        chosen = best_point(agg, WIDTH, float(limit))
        feasible = agg.loc[agg["peak_max_strain.ci_high"] <= limit]
        if feasible.empty:
            assert chosen is None
            continue
        top = feasible.loc[feasible["integrated_pore_density.mean"].idxmax()]
        assert chosen.value == top[WIDTH] and chosen.strain_bound <= limit

    # several parameters: best width for each body force
    two = pd.concat(
        [raw.assign(**{"flow.body_force": 0.04}), raw.assign(**{"flow.body_force": 0.06})]
    )
    two.loc[(two["flow.body_force"] == 0.06) & (two[WIDTH] == 12.0), "peak_max_strain"] += 0.1
    per_force = best_points(two, WIDTH, 0.25)
    assert per_force["flow.body_force"].tolist() == [0.04, 0.06]
    assert per_force[WIDTH].tolist() == [12.0, 14.0]
    assert best_point(two, WIDTH, 0.25).point == {WIDTH: 12.0, "flow.body_force": 0.04}


def test_an_incomplete_row_counts_as_not_finished():
    """An "incomplete" row (a transit at its step limit) enters no statistic and is counted in
    n_failed, as when the executor still called it failed."""
    raw = _known_table()
    raw.loc[5, "status"] = "incomplete"
    agg = aggregate(raw)
    assert agg["n_failed"].tolist() == [0, 1, 0] and agg["n_complete"].tolist() == [3, 2, 1]
