"""Integration tests of a whole run through the CLI and the Python API.

Every test runs tiny systems (a straight channel 20 x 10 rc, 600 particles, or 40 x 10, 1200
particles, for the interrupt tests) for a few hundred to a few thousand steps, so the file takes
well under a minute on two cores. The CLI is run as a subprocess, exactly as a user would run it.
"""

from __future__ import annotations

import copy
import json
import re
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import zipfile
from pathlib import Path
from typing import Any

import gsd.hoomd
import numpy as np
import pandas as pd
import pytest
import tomli_w

from mechanopore.config import ConfigError, load_config, parse_config
from mechanopore.simulation import Simulation

# ------------------------------------------------------------------------------------ helpers

_ENTRY = Path(sys.executable).parent / "mechanopore"
if _ENTRY.exists():
    CLI = [str(_ENTRY)]
elif shutil.which("mechanopore"):
    CLI = [shutil.which("mechanopore")]
else:
    CLI = [sys.executable, "-m", "mechanopore.cli"]

THERMO_COLUMNS = [
    "step",
    "time",
    "kin_x",
    "kin_y",
    "kin_rot",
    "pressure",
    "px",
    "py",
    "wall_crossings",
]
FIELD_KEYS = {
    "sums",
    "samples",
    "density",
    "vx",
    "vy",
    "temp_x",
    "temp_y",
    "spin",
    "temp_spin",
    "x",
    "y",
}
PARTICLE_ARRAYS = ("x", "y", "vx", "vy", "spin", "fx", "fy", "torque", "id", "kind")
TIMEOUT = 120

#: 600 particles, 600 steps: the workhorse configuration.
BASE: dict[str, Any] = {
    "channel": {"kind": "straight", "length": 20.0, "height": 10.0},
    "run": {
        "steps": 600,
        "thermo_every": 50,
        "trajectory_every": 200,
        "checkpoint_every": 200,
        "fields_every": 10,
        "soft_start_steps": 200,
    },
}

#: 1200 particles, 3000 steps (about 2 s): long enough to interrupt between checkpoints.
LONG: dict[str, Any] = {
    "channel": {"kind": "straight", "length": 40.0, "height": 10.0},
    "run": {
        "steps": 3000,
        "thermo_every": 50,
        "trajectory_every": 250,
        "checkpoint_every": 500,
        "fields_every": 10,
        "soft_start_steps": 200,
    },
}
LONG_SEED = 11


def merged(base: dict[str, Any], **sections: dict[str, Any]) -> dict[str, Any]:
    """A deep copy of ``base`` with the given sections updated key by key."""
    data = copy.deepcopy(base)
    for name, values in sections.items():
        data.setdefault(name, {}).update(values)
    return data


def write_config(path: Path, data: dict[str, Any]) -> Path:
    path.write_text(tomli_w.dumps(data))
    return path


def cli(*args: str | Path, timeout: float = TIMEOUT) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout, check=False
    )


def flat(text: str) -> str:
    """Output with every run of white space made one space (rich wraps long lines at 80)."""
    return " ".join(text.split())


def describe(proc: subprocess.CompletedProcess[str]) -> str:
    return f"exit {proc.returncode}\n--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}"


def run_ok(config: Path, out: Path, *extra: str | Path) -> subprocess.CompletedProcess[str]:
    proc = cli("run", config, "--out", out, "--no-progress", *extra)
    assert proc.returncode == 0, describe(proc)
    assert "Traceback" not in proc.stderr, describe(proc)
    return proc


def load_checkpoint(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def checkpoint_step(path: Path) -> int:
    """The step of ``path`` (-1 when missing); retries a read that races an atomic replace."""
    for _ in range(50):
        try:
            with np.load(path) as z:
                return int(z["step"])
        except FileNotFoundError:
            return -1
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            time.sleep(0.01)
    return -1


def by_id(ckpt: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    order = np.argsort(ckpt["id"], kind="stable")
    return {k: ckpt[k][order] for k in PARTICLE_ARRAYS}


def assert_same_particles(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    pa, pb = by_id(a), by_id(b)
    for k in PARTICLE_ARRAYS:
        assert pa[k].dtype == pb[k].dtype, k
        np.testing.assert_array_equal(pa[k], pb[k], err_msg=f"checkpoint array {k!r}")


def assert_same_checkpoint(a_path: Path, b_path: Path) -> None:
    """Bitwise equal state (sorted by id), counters and thermo log (field sums apart)."""
    a, b = load_checkpoint(a_path), load_checkpoint(b_path)
    assert_same_particles(a, b)
    for k in ("step", "engine_step", "seed", "crossings", "soft_start_crossings", "thermo"):
        np.testing.assert_array_equal(a[k], b[k], err_msg=f"checkpoint entry {k!r}")


def assert_same_fields(a: Path, b: Path) -> None:
    """Bitwise equal field sums in the final checkpoints and in fields.npz of two run folders."""
    ca, cb = load_checkpoint(a / "checkpoint.npz"), load_checkpoint(b / "checkpoint.npz")
    np.testing.assert_array_equal(ca["field_samples"], cb["field_samples"], err_msg="samples")
    diff = np.abs(ca["field_sums"] - cb["field_sums"])
    np.testing.assert_array_equal(
        ca["field_sums"],
        cb["field_sums"],
        err_msg=f"checkpoint field_sums (max |diff| {diff.max():.3g}, {np.count_nonzero(diff)} "
        f"of {diff.size} entries differ)",
    )
    with np.load(a / "fields.npz") as fa, np.load(b / "fields.npz") as fb:
        for k in sorted(FIELD_KEYS):
            np.testing.assert_array_equal(fa[k], fb[k], err_msg=f"fields.npz {k!r}")


def read_frames(path: Path) -> tuple[list[int], list[np.ndarray], list[np.ndarray]]:
    with gsd.hoomd.open(str(path), "r") as t:
        steps = [int(fr.configuration.step) for fr in t]
        pos = [np.array(fr.particles.position) for fr in t]
        vel = [np.array(fr.particles.velocity) for fr in t]
    return steps, pos, vel


def assert_same_run(a: Path, b: Path) -> None:
    """Two run folders hold bitwise identical thermo logs, trajectories and final checkpoints."""
    assert (a / "thermo.csv").read_bytes() == (b / "thermo.csv").read_bytes(), "thermo.csv differs"
    sa, pa, va = read_frames(a / "trajectory.gsd")
    sb, pb, vb = read_frames(b / "trajectory.gsd")
    assert sa == sb, "trajectory frame steps differ"
    for step, x, y in zip(sa, pa, pb, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f"trajectory positions at step {step}")
    for step, x, y in zip(sa, va, vb, strict=True):
        np.testing.assert_array_equal(x, y, err_msg=f"trajectory velocities at step {step}")
    assert_same_checkpoint(a / "checkpoint.npz", b / "checkpoint.npz")


def assert_outputs_loadable(out: Path) -> None:
    thermo = pd.read_csv(out / "thermo.csv")
    assert list(thermo.columns) == THERMO_COLUMNS
    with gsd.hoomd.open(str(out / "trajectory.gsd"), "r") as t:
        assert len(t) >= 1
        _ = t[len(t) - 1].particles.position
    load_checkpoint(out / "checkpoint.npz")
    with np.load(out / "fields.npz") as z:
        assert FIELD_KEYS <= set(z.files)
    json.loads((out / "summary.json").read_text())
    load_config(out / "config.toml")


def start_run(config: Path, out: Path, *extra: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [*CLI, "run", str(config), "--out", str(out), "--no-progress", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for_checkpoint(proc: subprocess.Popen[str], ckpt: Path, min_step: int) -> int:
    """Polls ``ckpt`` until its step is >= ``min_step``; fails if the run ends first."""
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        step = checkpoint_step(ckpt)
        if step >= min_step:
            return step
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(
                f"run ended (exit {proc.returncode}) before checkpoint step {min_step}:\n"
                f"{out}\n{err}"
            )
        time.sleep(0.005)
    proc.kill()
    pytest.fail(f"no checkpoint with step >= {min_step} within 60 s")


# ------------------------------------------------------------------------------------ fixtures


@pytest.fixture(scope="module")
def base_config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_config(tmp_path_factory.mktemp("cfg") / "base.toml", BASE)


@pytest.fixture(scope="module")
def base_run(tmp_path_factory: pytest.TempPathFactory, base_config: Path) -> Path:
    """The base configuration run once with seed 7 (shared by the output checks)."""
    out = tmp_path_factory.mktemp("base") / "run"
    run_ok(base_config, out, "--seed", "7")
    return out


@pytest.fixture(scope="module")
def long_config(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_config(tmp_path_factory.mktemp("cfg_long") / "long.toml", LONG)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory: pytest.TempPathFactory, long_config: Path) -> Path:
    """The long configuration run uninterrupted (the reference of the resume tests)."""
    out = tmp_path_factory.mktemp("long_ref") / "run"
    run_ok(long_config, out, "--seed", str(LONG_SEED))
    return out


# ------------------------------------------------------------------------------------ 1. outputs


def test_run_writes_every_output(base_run: Path) -> None:
    """A run folder holds config.toml, thermo.csv, trajectory.gsd, fields.npz, checkpoint.npz
    and summary.json, and every one of them loads."""
    for name in (
        "config.toml",
        "thermo.csv",
        "trajectory.gsd",
        "fields.npz",
        "checkpoint.npz",
        "summary.json",
    ):
        assert (base_run / name).is_file(), name
    assert_outputs_loadable(base_run)


def test_config_toml_is_resolved_with_seed(base_run: Path) -> None:
    """config.toml holds every section with every default filled in, and the seed given on the
    command line; it validates back to the same configuration."""
    raw = tomllib.loads((base_run / "config.toml").read_text())
    assert set(raw) == {
        "system",
        "fluid",
        "wall",
        "channel",
        "integrator",
        "flow",
        "run",
        "capsule",
        "protocol",
    }
    assert raw["run"]["seed"] == 7
    assert raw["system"]["kbt"] == 0.1
    assert raw["integrator"]["dt"] == 0.005
    assert raw["run"]["steps"] == BASE["run"]["steps"]
    assert raw["channel"]["length"] == 20.0
    cfg = load_config(base_run / "config.toml")
    expected = parse_config(merged(BASE, run={"seed": 7}))
    assert cfg == expected


def test_thermo_csv_columns_and_rows(base_run: Path) -> None:
    """thermo.csv has the documented columns and one row every thermo_every steps from 0 to
    run.steps, time = step * dt, integer step and wall-crossing counts."""
    lines = (base_run / "thermo.csv").read_text().splitlines()
    assert lines[0] == ",".join(THERMO_COLUMNS)
    t = pd.read_csv(base_run / "thermo.csv")
    r = BASE["run"]
    assert t["step"].tolist() == list(range(0, r["steps"] + 1, r["thermo_every"]))
    np.testing.assert_allclose(t["time"], t["step"] * 0.005, rtol=1e-12)
    assert t["step"].dtype.kind == "i"
    assert t["wall_crossings"].dtype.kind == "i"
    assert np.isfinite(t[THERMO_COLUMNS].to_numpy(dtype=float)).all()
    # the thermostat holds kBT = 0.1 roughly even on 600 particles
    assert 0.05 < t["kin_y"].iloc[len(t) // 2 :].mean() < 0.2


def test_trajectory_gsd_layout(base_run: Path) -> None:
    """trajectory.gsd opens with gsd.hoomd; every frame is 2D with box [Lx, Ly, 0, 0, 0, 0], N
    particles, positions in [-Lx/2, Lx/2) x [-Ly/2, Ly/2], z = 0; frames at 0,
    trajectory_every, ... run.steps."""
    lx, ly = BASE["channel"]["length"], BASE["channel"]["height"]
    n = int(json.loads((base_run / "summary.json").read_text())["n_particles"])
    assert n == len(load_checkpoint(base_run / "checkpoint.npz")["id"])
    with gsd.hoomd.open(str(base_run / "trajectory.gsd"), "r") as t:
        steps = [int(fr.configuration.step) for fr in t]
        for fr in t:
            step = fr.configuration.step
            assert fr.configuration.dimensions == 2
            np.testing.assert_array_equal(fr.configuration.box, [lx, ly, 0, 0, 0, 0])
            assert fr.particles.N == n
            p = np.asarray(fr.particles.position)
            assert p.shape == (n, 3)
            assert (p[:, 0] >= -lx / 2).all() and (p[:, 0] < lx / 2).all(), f"x at step {step}"
            assert (p[:, 1] >= -ly / 2).all() and (p[:, 1] <= ly / 2).all(), f"y at step {step}"
            assert (p[:, 2] == 0).all()
    r = BASE["run"]
    assert steps == list(range(0, r["steps"] + 1, r["trajectory_every"]))


def test_fields_npz_keys_and_shapes(base_run: Path) -> None:
    """fields.npz holds the raw sums, the sample count and the derived means on a grid of
    field_bin = 1 bins (20 x 10) with the bin centres x and y."""
    with np.load(base_run / "fields.npz") as z:
        assert FIELD_KEYS <= set(z.files), sorted(z.files)
        f = {k: z[k] for k in FIELD_KEYS}
    assert int(f["samples"]) > 0
    assert f["sums"].shape == (1, 7, 20, 10)
    for k in ("density", "vx", "vy", "temp_x", "temp_y", "spin", "temp_spin"):
        assert f[k].shape == (1, 20, 10), k
    np.testing.assert_allclose(f["x"], np.arange(20) + 0.5)
    np.testing.assert_allclose(f["y"], np.arange(10) + 0.5)


def test_fields_density_periodic_box(tmp_path: Path) -> None:
    """In a periodic box (no walls) the bin-averaged density of fields.npz is the configured
    density within 2 %."""
    data = merged(
        BASE,
        channel={"kind": "periodic"},
        flow={"body_force": 0.0},
        run={"steps": 300, "trajectory_every": 0, "checkpoint_every": 300},
    )
    out = tmp_path / "run"
    run_ok(write_config(tmp_path / "periodic.toml", data), out, "--seed", "3")
    with np.load(out / "fields.npz") as z:
        density = z["density"]
    assert np.isfinite(density).all()
    assert density.mean() == pytest.approx(3.0, rel=0.02)
    assert not (out / "trajectory.gsd").exists()


def test_summary_json(base_run: Path) -> None:
    """summary.json: status "complete", the seed, provenance with the git commit and the
    versions, the resolved config, and a positive ns_per_particle_step."""
    s = json.loads((base_run / "summary.json").read_text())
    assert s["status"] == "complete"
    assert s["seed"] == 7
    assert s["steps_done"] == BASE["run"]["steps"]
    assert s["n_particles"] == len(load_checkpoint(base_run / "checkpoint.npz")["id"])
    prov = s["provenance"]
    assert re.fullmatch(r"[0-9a-f]{40}(-dirty)?", prov["git_commit"]), prov["git_commit"]
    for key in ("mechanopore", "mechanopore_core", "python", "numpy", "gsd"):
        assert prov[key] and prov[key] != "not installed", key
    cfg = load_config(base_run / "config.toml")
    assert s["config"] == json.loads(json.dumps(cfg.model_dump(by_alias=True)))
    assert s["config"]["run"]["seed"] == 7
    assert isinstance(s["ns_per_particle_step"], float) and s["ns_per_particle_step"] > 0


def test_checkpoint_contents(base_run: Path) -> None:
    """checkpoint.npz of a finished run holds the state at step run.steps, the seed and the
    thermo log equal to thermo.csv."""
    c = load_checkpoint(base_run / "checkpoint.npz")
    assert int(c["step"]) == BASE["run"]["steps"]
    assert int(c["seed"]) == 7
    n = len(c["id"])
    assert sorted(c["id"].tolist()) == list(range(n))
    for k in PARTICLE_ARRAYS:
        assert c[k].shape == (n,), k
    t = pd.read_csv(base_run / "thermo.csv")
    np.testing.assert_array_equal(c["thermo"], t[THERMO_COLUMNS].to_numpy(dtype=float))


def test_rerun_of_resolved_config_is_identical(base_run: Path, tmp_path: Path) -> None:
    """Running the written config.toml again (its seed, no --seed) in another folder gives a
    byte-identical thermo.csv, trajectory, fields and final checkpoint (determinism)."""
    out = tmp_path / "again"
    proc = run_ok(base_run / "config.toml", out)
    assert "no seed given" not in proc.stdout
    assert (out / "thermo.csv").read_bytes() == (base_run / "thermo.csv").read_bytes()
    assert_same_run(base_run, out)
    assert_same_fields(base_run, out)


# ------------------------------------------------------------------------------------ 2. errors

BAD_CONFIGS = {
    "fluid.gama": {"fluid": {"gama": 45.0}},
    "system.kbt": {"system": {"kbt": -0.1}},
    "integrator.dt": {"integrator": {"dt": 0.5}},
    "run.steps": {"run": {"steps": 10.5}},
}


@pytest.mark.parametrize("command", ["run", "check"])
@pytest.mark.parametrize("field", sorted(BAD_CONFIGS))
def test_config_error_exit_2_names_field(tmp_path: Path, command: str, field: str) -> None:
    """An invalid config makes `run` and `check` exit 2 with the dotted field path on stderr and
    no traceback; nothing is run."""
    path = write_config(tmp_path / "bad.toml", merged(BASE, **BAD_CONFIGS[field]))
    out = tmp_path / "out"
    args = ["run", path, "--out", out, "--seed", "1", "--no-progress"]
    proc = cli(*args) if command == "run" else cli("check", path)
    assert proc.returncode == 2, describe(proc)
    assert field in proc.stderr, describe(proc)
    assert "Traceback" not in proc.stderr + proc.stdout, describe(proc)
    assert not (out / "checkpoint.npz").exists()


@pytest.mark.parametrize("command", ["run", "check"])
def test_missing_config_file_exit_2(tmp_path: Path, command: str) -> None:
    """A config file that does not exist: exit 2, the file named, no traceback."""
    missing = tmp_path / "nope.toml"
    if command == "run":
        proc = cli("run", missing, "--out", tmp_path / "out", "--seed", "1", "--no-progress")
    else:
        proc = cli("check", missing)
    assert proc.returncode == 2, describe(proc)
    assert "nope.toml" in flat(proc.stderr), describe(proc)
    assert "not found" in flat(proc.stderr), describe(proc)
    assert "Traceback" not in proc.stderr + proc.stdout, describe(proc)


def test_check_good_configs(base_config: Path) -> None:
    """`mechanopore check` exits 0 on valid configs (the test config and a shipped example)."""
    shipped = Path(__file__).resolve().parents[1] / "fixtures" / "good" / "straight_f004.toml"
    for path in (base_config, shipped):
        proc = cli("check", path)
        assert proc.returncode == 0, describe(proc)
        assert "configuration is valid" in proc.stdout, describe(proc)
        assert "Traceback" not in proc.stderr


# --------------------------------------------------------------------------------- 3./4. interrupts


def _interrupt_and_resume(
    root: Path, config: Path, sig: signal.Signals, min_step: int
) -> dict[str, Any]:
    """Starts the long run, sends ``sig`` once its checkpoint reaches ``min_step``, copies the
    folder as it was left to ``root/interrupted``, then runs the same command again in
    ``root/run``. Returns both processes' results and the folders."""
    out = root / "run"
    proc = start_run(config, out, "--seed", str(LONG_SEED))
    seen = wait_for_checkpoint(proc, out / "checkpoint.npz", min_step)
    if sig == signal.SIGKILL:
        # land between two checkpoints, after frames past the checkpoint: half an interval
        # after the next one, timed as it goes (a fixed 0.1 s let the run reach its last
        # checkpoint first once it got fast enough)
        t_seen = time.monotonic()
        wait_for_checkpoint(proc, out / "checkpoint.npz", seen + 1)
        time.sleep(0.5 * (time.monotonic() - t_seen))
    if proc.poll() is not None:
        pytest.fail(f"run ended before the signal: {proc.communicate()}")
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=TIMEOUT)
    first = subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr)
    snapshot = root / "interrupted"
    shutil.copytree(out, snapshot)
    again = cli("run", config, "--out", out, "--seed", str(LONG_SEED), "--no-progress")
    return {"first": first, "again": again, "seen": seen, "snapshot": snapshot, "out": out}


@pytest.fixture(scope="module")
def sigint_case(tmp_path_factory: pytest.TempPathFactory, long_config: Path) -> dict[str, Any]:
    """The long run stopped by SIGINT after its first checkpoint past step 0, then resumed."""
    return _interrupt_and_resume(tmp_path_factory.mktemp("sigint"), long_config, signal.SIGINT, 1)


@pytest.fixture(scope="module")
def sigkill_case(tmp_path_factory: pytest.TempPathFactory, long_config: Path) -> dict[str, Any]:
    """The long run killed by SIGKILL between checkpoints (past step 1000), then resumed."""
    root = tmp_path_factory.mktemp("sigkill")
    return _interrupt_and_resume(root, long_config, signal.SIGKILL, 1000)


def _assert_resumed_and_complete(case: dict[str, Any], from_step: int) -> None:
    again = case["again"]
    assert again.returncode == 0, describe(again)
    assert "Traceback" not in again.stderr, describe(again)
    assert f"resuming from step {from_step}" in flat(again.stdout), describe(again)
    summary = json.loads((case["out"] / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["resumed"] is True
    assert summary["steps_done"] == LONG["run"]["steps"]


def test_sigint_exits_130_with_loadable_outputs(sigint_case: dict[str, Any]) -> None:
    """SIGINT mid-run: exit 130, no traceback, summary status "interrupted" at a step before the
    end, a checkpoint at that step, and every output file loadable."""
    first, snap = sigint_case["first"], sigint_case["snapshot"]
    assert first.returncode == 130, describe(first)
    assert "Traceback" not in first.stderr, describe(first)
    summary = json.loads((snap / "summary.json").read_text())
    assert summary["status"] == "interrupted", summary["status"]
    done = summary["steps_done"]
    assert 0 < done < LONG["run"]["steps"], done
    assert_outputs_loadable(snap)
    assert checkpoint_step(snap / "checkpoint.npz") == done
    assert pd.read_csv(snap / "thermo.csv")["step"].iloc[-1] == done


def test_sigint_resume_is_bitwise_identical(
    sigint_case: dict[str, Any], long_reference: Path
) -> None:
    """The same command after SIGINT resumes from the interrupted step, completes, and its
    thermo.csv, trajectory (frame steps, positions, velocities) and final checkpoint (particle
    arrays sorted by id, counters, thermo log) equal an uninterrupted run's bitwise."""
    done = json.loads((sigint_case["snapshot"] / "summary.json").read_text())["steps_done"]
    _assert_resumed_and_complete(sigint_case, done)
    assert_same_run(long_reference, sigint_case["out"])


def test_sigint_resume_fields_bitwise_identical(
    sigint_case: dict[str, Any], long_reference: Path
) -> None:
    """After a SIGINT resume, the accumulated field sums (checkpoint field_sums and fields.npz)
    equal an uninterrupted run's bitwise, like every other checkpoint array."""
    assert_same_fields(long_reference, sigint_case["out"])


def test_sigkill_leaves_loadable_checkpoint(sigkill_case: dict[str, Any]) -> None:
    """After SIGKILL between checkpoints the folder holds a loadable checkpoint (step >= 1000,
    before the end) and a thermo.csv that parses and ends at a checkpoint: the checkpoint's
    step, or the next one's when the kill fell between the group's renames.

    The two are staged as one group before the first rename (written one after the other, a
    kill between them left thermo.csv a checkpoint ahead in 2 of 33 random kills, 0 of 99 as a
    group). POSIX renames one name at a time, so a kill between two renames, which a loaded
    machine's journal can stretch to milliseconds, leaves the tables one checkpoint ahead
    (seen once in nine ``make test`` runs); the resume rewrites them from the checkpoint
    (``test_sigkill_resume_is_bitwise_identical``). Rows written outside the group would end
    between checkpoints and fail here."""
    first, snap = sigkill_case["first"], sigkill_case["snapshot"]
    assert first.returncode == -signal.SIGKILL, describe(first)
    step = checkpoint_step(snap / "checkpoint.npz")
    assert 1000 <= step < LONG["run"]["steps"], step
    load_checkpoint(snap / "checkpoint.npz")
    every = LONG["run"]["checkpoint_every"]
    assert pd.read_csv(snap / "thermo.csv")["step"].iloc[-1] in (step, step + every)


def test_sigkill_resume_is_bitwise_identical(
    sigkill_case: dict[str, Any], long_reference: Path
) -> None:
    """The same command after SIGKILL resumes from the last checkpoint and the final thermo.csv,
    trajectory frames (steps, positions, velocities) and checkpoint (particle arrays sorted by
    id, counters, thermo log) equal an uninterrupted run's bitwise."""
    step = checkpoint_step(sigkill_case["snapshot"] / "checkpoint.npz")
    _assert_resumed_and_complete(sigkill_case, step)
    assert_same_run(long_reference, sigkill_case["out"])


def test_sigkill_resume_fields_bitwise_identical(
    sigkill_case: dict[str, Any], long_reference: Path
) -> None:
    """After a SIGKILL resume, the accumulated field sums (checkpoint field_sums and fields.npz)
    equal an uninterrupted run's bitwise."""
    assert_same_fields(long_reference, sigkill_case["out"])


# ------------------------------------------------------------------------------------ 5. threads


def test_threads_do_not_change_results(tmp_path: Path, base_config: Path) -> None:
    """--threads 1 and --threads 2 give bitwise identical final particle states (sorted by id),
    and also identical thermo.csv, trajectory and field sums."""
    one, two = tmp_path / "t1", tmp_path / "t2"
    run_ok(base_config, one, "--seed", "5", "--threads", "1")
    run_ok(base_config, two, "--seed", "5", "--threads", "2")
    assert json.loads((two / "summary.json").read_text())["threads"] == 2
    a, b = load_checkpoint(one / "checkpoint.npz"), load_checkpoint(two / "checkpoint.npz")
    assert int(a["step"]) == int(b["step"]) == BASE["run"]["steps"]
    assert_same_particles(a, b)
    assert_same_run(one, two)
    assert_same_fields(one, two)


# ------------------------------------------------------------------------------------ 6. blow-up

BLOWUP_RE = re.compile(r"blow-up at step (\d+), particle (\d+)")


def _check_blowup(tmp_path: Path, data: dict[str, Any]) -> tuple[int, int, Path]:
    out = tmp_path / "run"
    proc = cli("run", write_config(tmp_path / "blow.toml", data), "--out", out, "--seed", "1")
    assert proc.returncode == 1, describe(proc)
    assert "Traceback" not in proc.stderr + proc.stdout, describe(proc)
    m = BLOWUP_RE.search(flat(proc.stderr))
    assert m, describe(proc)
    step, particle = int(m.group(1)), int(m.group(2))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert m.group(0) in summary["error"]
    assert 0 <= particle < summary["n_particles"]
    ckpt = load_checkpoint(out / "checkpoint.npz")
    assert len(ckpt["id"]) == summary["n_particles"]
    assert np.isfinite(ckpt["x"]).all() and np.isfinite(ckpt["vx"]).all()
    return step, int(ckpt["step"]), out


def test_blowup_exit_1_with_step_and_particle(tmp_path: Path) -> None:
    """dt = 0.05 with no soft start on a random start blows up: exit 1, "blow-up at step N,
    particle K" on stderr, no traceback, summary status "failed", the last good checkpoint kept
    (finite, at a step before N)."""
    data = merged(
        BASE,
        integrator={"dt": 0.05},
        run={"soft_start_steps": 0, "steps": 500, "checkpoint_every": 100},
    )
    step, ckpt_step, _ = _check_blowup(tmp_path, data)
    assert ckpt_step < step


def test_blowup_keeps_the_thermo_rows_past_the_checkpoint(tmp_path: Path) -> None:
    """A body force of 300 after the soft start blows up some 30 steps in, long after the
    checkpoint at step 0: thermo.csv keeps every row up to the step before the blow-up (they
    used to be lost with the run), all finite; the checkpoint stays the last good one."""
    data = merged(
        BASE,
        flow={"body_force": 300.0},
        run={"steps": 200, "thermo_every": 1, "checkpoint_every": 1000},
    )
    step, ckpt_step, out = _check_blowup(tmp_path, data)
    rows = np.loadtxt(out / "thermo.csv", delimiter=",", skiprows=1, ndmin=2)
    assert step > 5 and ckpt_step == 0
    assert rows[:, 0].astype(int).tolist() == list(range(step))
    assert np.isfinite(rows).all()


def test_blowup_step_counts_production_steps(tmp_path: Path) -> None:
    """With a soft start, the step N in "blow-up at step N" counts production steps like every
    output (thermo.csv, checkpoint, summary): last good checkpoint step < N <= run.steps.
    A huge body force (1e4) after a 200-step soft start blows up within a few steps."""
    data = merged(BASE, flow={"body_force": 1e4}, run={"steps": 100, "checkpoint_every": 50})
    step, ckpt_step, _ = _check_blowup(tmp_path, data)
    assert ckpt_step < step <= data["run"]["steps"], (
        f"message says step {step}; last good checkpoint at production step {ckpt_step}; "
        f"run.steps = {data['run']['steps']}; soft_start_steps = {data['run']['soft_start_steps']}"
    )


# ------------------------------------------------------------------------------------ 7. refusal


def test_resume_refuses_other_physics_and_fresh_restarts(tmp_path: Path) -> None:
    """A folder with a checkpoint refuses a run of a different physical config (non-zero exit,
    the differing field named, the folder left as it was); --fresh starts over with the new
    config."""
    data = merged(BASE, run={"steps": 200})
    out = tmp_path / "run"
    run_ok(write_config(tmp_path / "a.toml", data), out, "--seed", "2")
    before = (out / "checkpoint.npz").read_bytes()

    other = write_config(tmp_path / "b.toml", merged(data, flow={"body_force": 0.1}))
    proc = cli("run", other, "--out", out, "--seed", "2", "--no-progress")
    assert proc.returncode != 0, describe(proc)
    assert "flow.body_force" in flat(proc.stderr), describe(proc)
    assert "Traceback" not in proc.stderr, describe(proc)
    assert (out / "checkpoint.npz").read_bytes() == before
    assert load_config(out / "config.toml").flow.body_force == 0.06

    run_ok(other, out, "--seed", "2", "--fresh")
    assert load_config(out / "config.toml").flow.body_force == 0.1
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete"
    assert summary["resumed"] is False
    assert summary["config"]["flow"]["body_force"] == 0.1
    assert summary["steps_done"] == 200


def test_resume_refuses_other_seed(tmp_path: Path) -> None:
    """Rerunning a folder with another --seed is refused (non-zero exit, both seeds named)."""
    path = write_config(tmp_path / "a.toml", merged(BASE, run={"steps": 100}))
    out = tmp_path / "run"
    run_ok(path, out, "--seed", "2")
    proc = cli("run", path, "--out", out, "--seed", "3", "--no-progress")
    assert proc.returncode != 0, describe(proc)
    text = flat(proc.stderr)
    assert "seed 2" in text and "3" in text, describe(proc)
    assert "Traceback" not in proc.stderr, describe(proc)


def test_resume_refuses_another_engine_version(tmp_path: Path) -> None:
    """A checkpoint stamped with another engine trajectory version is not continued (it would
    mix two engines' trajectories); the folder records this engine's version."""
    path = write_config(tmp_path / "a.toml", merged(BASE, run={"steps": 100}))
    out = tmp_path / "run"
    run_ok(path, out, "--seed", "2")
    stamp = json.loads((out / "engine.json").read_text())
    summary = json.loads((out / "summary.json").read_text())
    assert stamp["trajectory_version"] == summary["provenance"]["trajectory_version"] >= 1
    (out / "engine.json").write_text(json.dumps({"trajectory_version": 99}))
    before = (out / "checkpoint.npz").read_bytes()
    proc = cli("run", path, "--out", out, "--seed", "2", "--steps", "200", "--no-progress")
    assert proc.returncode != 0, describe(proc)
    assert "trajectory version 99" in flat(proc.stderr), describe(proc)
    assert "Traceback" not in proc.stderr, describe(proc)
    assert (out / "checkpoint.npz").read_bytes() == before
    run_ok(path, out, "--seed", "2", "--fresh")
    assert json.loads((out / "engine.json").read_text()) == stamp


# ------------------------------------------------------------------------------------ 8. API


def test_python_api_requires_seed(tmp_path: Path) -> None:
    """Simulation(cfg, dir) without a seed (none in the config either) raises ConfigError
    naming run.seed."""
    cfg = parse_config(BASE)
    assert cfg.run.seed is None
    with pytest.raises(ConfigError) as info:
        Simulation(cfg, tmp_path / "run", seed=None, progress=False)
    assert "run.seed" in str(info.value)
    assert any(path == "run.seed" for path, _ in info.value.problems)


def test_python_api_run_returns_summary(tmp_path: Path) -> None:
    """Simulation(cfg, dir, seed=1, progress=False).run() completes and returns the summary
    dict, the same as summary.json."""
    cfg = parse_config(merged(BASE, run={"steps": 200}))
    out = tmp_path / "run"
    summary = Simulation(cfg, out, seed=1, progress=False).run()
    assert isinstance(summary, dict)
    assert summary["status"] == "complete"
    assert summary["seed"] == 1
    assert summary["steps_done"] == 200
    on_disk = json.loads((out / "summary.json").read_text())
    assert json.loads(json.dumps(summary)) == on_disk
    assert load_config(out / "config.toml").run.seed == 1


def test_resume_rewrites_a_trajectory_cut_short(tmp_path: Path) -> None:
    """A trajectory.gsd cut short on disk while checkpoint.npz is good: the resume keeps the
    frames that can be read, says what was lost, and continues (it used to fail)."""
    data = merged(BASE, run={"steps": 400, "trajectory_every": 50, "checkpoint_every": 400})
    cfg = write_config(tmp_path / "a.toml", data)
    out = tmp_path / "run"
    run_ok(cfg, out, "--seed", "3")
    gsd_path = out / "trajectory.gsd"
    raw = gsd_path.read_bytes()
    gsd_path.write_bytes(raw[: len(raw) * 6 // 10])
    proc = cli("run", cfg, "--out", out, "--steps", "600", "--no-progress")
    assert proc.returncode == 0, describe(proc)
    assert "trajectory.gsd was damaged" in flat(proc.stderr), describe(proc)
    with gsd.hoomd.open(str(gsd_path), "r") as t:
        steps = [int(fr.configuration.step) for fr in t]
    assert steps == sorted(steps) and steps[-1] == 600
    assert set(range(450, 601, 50)) <= set(steps)
