"""Examples are tests: every example configuration validates, and the README's example runs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mechanopore.config import load_config
from mechanopore.studies.sweep import load_sweep

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_validates(path):
    """Each example is a valid run configuration or a valid sweep."""
    if path.name.startswith("sweep"):
        sweep = load_sweep(path)
        assert sweep.runs
    else:
        cfg = load_config(path)
        assert cfg.run.steps >= 0


def test_poiseuille_example_runs(tmp_path):
    """`mechanopore run examples/poiseuille.toml` (the README's example), shortened to 10 steps
    after a short soft start, writes its outputs."""
    cfg = (ROOT / "examples" / "poiseuille.toml").read_text()
    cfg = cfg.replace("[run]", "[run]\nsoft_start_steps = 200", 1)
    path = tmp_path / "poiseuille.toml"
    path.write_text(cfg)
    out = tmp_path / "run"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mechanopore.cli",
            "run",
            str(path),
            "--out",
            str(out),
            "--steps",
            "10",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "complete" and summary["n_particles"] == 36000


def test_readme_observer_example_runs(tmp_path):
    """The README's own-observer example runs as written (from the repository root) and its
    observer is called every 100 steps."""
    text = (ROOT / "README.md").read_text()
    blocks = text.split("```python\n")
    code = next(b.split("```")[0] for b in blocks[1:] if "class MeanVelocity" in b)
    code += "\nassert [r[0] for r in mean.rows] == [100, 200, 300, 400, 500], mean.rows\n"
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    step, velocity = eval(proc.stdout.strip())  # noqa: S307 (our own printed tuple)
    assert step == 500 and velocity > 0.0  # the body force drives the flow along +x


def test_readme_quick_start_is_two_make_commands():
    """The README's quick start is exactly `make study` and `make test`."""
    text = (ROOT / "README.md").read_text()
    block = text.split("## Quick start", 1)[1].split("```", 2)[1]
    commands = [ln.split("#")[0].strip() for ln in block.splitlines()[1:] if ln.strip()]
    assert commands == ["make study", "make test"]
