"""The outputs of a transit and of a run are pinned: the same configuration and seed give the
same bits, whichever Python code drives the engine (issue 9: "the study's outputs are unchanged
for the same seed, same numbers before and after").

The hashes were first taken at commit 751498b (trajectory version 2), before the one driver and
its observers replaced the two engine loops of ``Simulation`` and ``run_transit``; they held
after. They were re-pinned for trajectory version 3 (the Verlet neighbour list); the transit's
frame times, steps and inside counts kept their hashes, the bead and centre positions did not.
When ``integrator.pair_precision`` became ``"mixed"`` by default, the pins of the double
kernel were kept (the runs name it) and those of the mixed kernel, the default, were added:
each precision's bits are pinned. Both were re-pinned for trajectory version 4 (the list's
rebuild rule measured from the middle of the displacements): again the transit's frame times,
steps and counts kept their hashes, the positions and the run's outputs did not. They change
only with the engine's trajectory (re-pin them together with
``crates/mechanopore-core/tests/fingerprint.rs`` and a ``TRAJECTORY_VERSION`` bump) or with a
deliberate change of the protocol, said in docs/decisions.md."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from mechanopore import _core
from mechanopore.config import parse_config
from mechanopore.protocols.transit import run_transit
from mechanopore.simulation import Simulation
from mechanopore.studies.paper import study_runs

TRANSIT_PINS = {
    "double": {
        "time": "8dd490c89ff527c7",
        "step": "e26aeac9304893d7",
        "beads": "ebd52385e323d86b",
        "centre": "bb53c189820360d8",
        "n_inside": "c0789c317b1c392f",
        "n_wrong_side": "ddaa86e8c6cd19b5",
    },
    "mixed": {
        "time": "8dd490c89ff527c7",
        "step": "e26aeac9304893d7",
        "beads": "5e314799fb7f9bb7",
        "centre": "2a9c198db199fa30",
        "n_inside": "c0789c317b1c392f",
        "n_wrong_side": "ddaa86e8c6cd19b5",
    },
}
RUN_PINS = {
    "double": {"thermo": "fc700e6d6fd13050", "x": "414043de10bfea86", "fields": "5d4b3f770c9c9365"},
    "mixed": {"thermo": "acb4b3476ebffbf1", "x": "184bf1153acdfc3a", "fields": "bd5baf65ec4d201c"},
}
PRECISIONS = pytest.mark.parametrize("precision", ["double", "mixed"])


def _h(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


pytestmark = pytest.mark.skipif(
    _core.TRAJECTORY_VERSION != 4, reason="pinned at trajectory version 4: re-pin"
)


@PRECISIONS
def test_quick_study_transit_is_pinned(tmp_path, precision):
    """The quick study's W = 3.2 transit, 600 steps (31 frames), seed 1."""
    run = [r for r in study_runs(quick=True, seeds=1) if r.series == "constriction"][0]
    data = dict(run.config)
    data["protocol"] = dict(data["protocol"], max_transit_steps=600)
    data["integrator"] = dict(data.get("integrator", {}), pair_precision=precision)
    s = run_transit(parse_config(data), tmp_path / "t", seed=1, flow_cache=tmp_path / "cache")
    assert s["frames"] == 31
    with np.load(tmp_path / "t" / "capsule.npz") as z:
        got = {k: _h(np.ascontiguousarray(z[k]).tobytes()) for k in TRANSIT_PINS["double"]}
    assert got == TRANSIT_PINS[precision], got


@PRECISIONS
def test_run_with_an_impermeable_capsule_is_pinned(tmp_path, precision):
    """``mechanopore run`` of a small constriction with an impermeable capsule: thermo.csv,
    the final positions and the binned fields, with checkpoints and frames on the way."""
    cfg = parse_config(
        {
            "channel": {
                "kind": "constriction",
                "length": 60,
                "height": 16,
                "constriction_width": 8,
                "inlet_length": 15,
                "converging_length": 10,
                "constriction_length": 10,
                "diverging_length": 10,
                "outlet_length": 15,
            },
            "capsule": {
                "enabled": True,
                "centres": [[10, 8]],
                "diameter": 6.0,
                "membrane": "impermeable",
            },
            "flow": {"body_force": 0.05},
            "integrator": {"pair_precision": precision},
            "protocol": {"target_x": 50},
            "run": {
                "steps": 400,
                "thermo_every": 50,
                "trajectory_every": 100,
                "checkpoint_every": 200,
                "seed": 3,
                "threads": 1,
            },
        }
    )
    out = tmp_path / "sim"
    summary = Simulation(cfg, out, progress=False).run()
    assert summary["status"] == "complete" and summary["steps_done"] == 400
    got = {"thermo": _h((out / "thermo.csv").read_bytes())}
    with np.load(out / "checkpoint.npz") as z:
        got["x"] = _h(z["x"].tobytes())
    with np.load(out / "fields.npz") as z:
        got["fields"] = _h(z["sums"].tobytes())
    assert got == RUN_PINS[precision], got
