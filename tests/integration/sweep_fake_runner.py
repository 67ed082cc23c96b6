"""A cheap stand-in for ``run_transit`` and ``transit_metrics``, for the sweep tests.

``run(cfg, out_dir, *, seed, progress, flow_cache)`` writes ``result.json`` and
``summary.json`` into ``out_dir`` with metrics that are smooth functions of the constriction
width W and the seed (the integrated pore density peaks at W = 12, the peak strain falls with
W), and appends one line per call to ``out_dir/calls.log`` (so tests can count invocations).
Like the real runner it is resumable: on a folder with a complete summary it returns it
without recomputing.

It is steered by ``fake_control.json`` in the sweep folder (``out_dir/../..``):
``{"sleep": seconds, "fail_widths": [W, ...]}``.
"""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path
from typing import Any

from mechanopore.config import dump_config
from mechanopore.io.provenance import write_engine_stamp


def _control(out_dir: Path) -> dict[str, Any]:
    path = out_dir.parent.parent / "fake_control.json"
    return json.loads(path.read_text()) if path.is_file() else {}


def fake_metrics(width: float, seed: int) -> dict[str, Any]:
    return {
        "peak_max_strain": 0.05 + 2.4 / width + 0.01 * (seed - 2),
        "avg_positive_strain_entry": 0.01 * width + 0.001 * seed,
        "peak_pore_density": 60.0 - abs(width - 12.0) + 0.5 * seed,
        "integrated_pore_density": 100.0 - (width - 12.0) ** 2 + seed,
        "exit_shape": "bullet" if width < 12 else "ellipse",
    }


def run(cfg, out_dir, *, seed, progress=False, flow_cache=None):
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with open(out_dir / "calls.log", "a") as fh:
        fh.write(f"{os.getpid()} {time.time():.3f}\n")
    summary_path = out_dir / "summary.json"
    if summary_path.is_file():
        summary = json.loads(summary_path.read_text())
        if summary.get("status") == "complete":
            return summary
    ctl = _control(out_dir)
    time.sleep(float(ctl.get("sleep", 0.0)))
    width = cfg.channel.constriction_width
    if width in ctl.get("fail_widths", []):
        raise RuntimeError(f"fake failure at W = {width:g}")
    result = {"width": width, "seed": seed, "metrics": fake_metrics(width, seed)}
    (out_dir / "result.json").write_text(json.dumps(result))
    write_engine_stamp(out_dir)  # as run_transit does: the stamp, then the config
    dump_config(cfg, out_dir / "config.toml")  # (what --reuse matches)
    summary = {
        "status": "complete",
        "seed": seed,
        "threads": cfg.run.threads,
        "config_seed": cfg.run.seed,
        "rayon_threads": os.environ.get("RAYON_NUM_THREADS"),
        "progress": progress,
        "flow_cache": None if flow_cache is None else str(flow_cache),
        "pid": os.getpid(),
    }
    summary_path.write_text(json.dumps(summary))
    return summary


def load(folder):
    return json.loads((Path(folder) / "result.json").read_text())


def metrics(run_data):
    return dict(run_data["metrics"])


def run_incomplete(cfg, out_dir, *, seed, progress=False, flow_cache=None):
    """Like a transit whose capsule never reaches the target (status "incomplete")."""
    return {"status": "incomplete", "warnings": ["the capsule did not reach x = 265.0"]}


def metrics_with_sigint(run_data):
    """`metrics`, with a SIGINT to this process in the middle (a Ctrl-C as the metrics run)."""
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.05)  # the handler, if any, runs here
    return metrics(run_data)


def run_then_sigint(cfg, out_dir, *, seed, progress=False, flow_cache=None):
    """`run`, then a KeyboardInterrupt as if a Ctrl-C came right after the summary was
    written and before the runner returned."""
    run(cfg, out_dir, seed=seed, progress=progress, flow_cache=flow_cache)
    raise KeyboardInterrupt


def run_incomplete_then_sigint(cfg, out_dir, *, seed, progress=False, flow_cache=None):
    """A KeyboardInterrupt before the run wrote its summary."""
    Path(out_dir).mkdir(parents=True, exist_ok=True)
    raise KeyboardInterrupt
