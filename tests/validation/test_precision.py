"""Mixed and double pair precision give the same statistics (issue 11, §4; physics.md §3.1).

The periodic 20×20 box at ρ = 3 of T-06 (paper parameters, uniform noise), run once with
``integrator.pair_precision = "double"`` and once with ``"mixed"`` from the same start: the
translational and rotational temperatures and the virial pressure agree within 3 standard errors
of their difference. Each error is the standard error of the mean over consecutive blocks of the
samples (10 blocks of 4000 steps, far longer than the few-step correlation time of these
quantities). About 5 s per precision on one core (2000 + 2000 + 40 000 steps of 1200 particles).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mechanopore import geometry
from mechanopore.analysis.stats import block_mean_error

BULK = {
    "channel": {"kind": "periodic", "length": 20.0, "height": 20.0},
    "flow": {"body_force": 0.0},
}
BLOCKS = 10


def _sample(make_engine, precision: str) -> dict[str, tuple[float, float]]:
    e, cfg = make_engine(
        BULK,
        seed=5,
        model={"pair_precision": precision},
        soft_steps=2000,
        eq_steps=2000,
    )
    area = geometry.fluid_area(cfg.channel.to_geometry())
    rows = []
    for _ in range(2000):
        e.run(20)
        t = e.thermo()
        rows.append(
            (
                0.5 * (t["kin_x"] + t["kin_y"]),
                t["kin_rot"],
                (t["kinetic_sum"] + t["virial_sum"]) / (2.0 * area),
            )
        )
    a = np.array(rows)
    return {k: block_mean_error(a[:, i], BLOCKS) for i, k in enumerate(("kbt", "kbt_rot", "p"))}


@pytest.fixture(scope="module")
def both(make_engine):
    return {p: _sample(make_engine, p) for p in ("double", "mixed")}


@pytest.mark.parametrize("quantity", ["kbt", "kbt_rot", "p"])
def test_mixed_precision_matches_double(both, quantity):
    (md, ed), (mm, em) = both["double"][quantity], both["mixed"][quantity]
    sigma = math.hypot(ed, em)
    print(
        f"\n[precision] {quantity}: double {md:.5f} ± {ed:.5f}, mixed {mm:.5f} ± {em:.5f}, "
        f"difference {(mm - md) / sigma:+.2f} sigma"
    )
    assert sigma > 0
    assert abs(mm - md) < 3.0 * sigma, (quantity, md, ed, mm, em)
    if quantity != "p":
        # and both are the thermostat's temperature (the T-06 short tolerance)
        assert md == pytest.approx(0.1, rel=0.03) and mm == pytest.approx(0.1, rel=0.03)
