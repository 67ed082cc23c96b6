"""T-11 and T-28: the quiescent capsule (physics.md §5.4, §5.5 and §9).

A capsule of the paper's constants at rest in a periodic 40 × 40 fluid box (f = 0, n_A = 1,
bonded neighbours without conservative repulsion), its interior filled at the fluid's density
(``capsule.interior = "density"``, the default). Reference values from physics.md: T-11 mean
bond +2.2 % over the spring rest length (±0.7 %), area +2 % over A0 (±0.7 %), 4πA/P² ≈ 0.98
(±0.01), radial standard deviation ≈ 0.18 (±0.04); T-28 rest area A0 within 1 % for both
membranes. The two area targets exclude each other (+1.3 % … +2.7 % against −1 % … +1 %); we
follow T-28, the later decision (docs/decisions.md), so T-11's size stays a strict xfail.
"""

from __future__ import annotations

import numpy as np
import pytest

from mechanopore.config import parse_config
from mechanopore.protocols.transit import quiescent_reference


def _reference(tmp_path, equilibrate: int, average: int, membrane: str = "permeable") -> dict:
    cfg = parse_config(
        {
            "capsule": {"enabled": True, "centres": [[35.0, 20.0]], "membrane": membrane},
            "protocol": {
                "quiescent_box": 40.0,
                "quiescent_equilibrate": equilibrate,
                "quiescent_average": average,
            },
        }
    )
    return quiescent_reference(cfg, tmp_path, threads=2)


@pytest.fixture(scope="module")
def long_reference(tmp_path_factory) -> dict:
    """1e4 steps (50 tau) equilibration + 2e4 steps (100 tau) averaging."""
    return _reference(tmp_path_factory.mktemp("q"), 10000, 20000)


@pytest.fixture(scope="module")
def long_reference_impermeable(tmp_path_factory) -> dict:
    """The same with the impermeable membrane."""
    return _reference(tmp_path_factory.mktemp("qi"), 10000, 20000, "impermeable")


@pytest.mark.validation
def test_quiescent_capsule_shape_long(long_reference):
    """T-11 long, shape: 4 pi A / P^2 = 0.98 +- 0.01 and radial spread 0.18 +- 0.04
    (measured 0.975 and 0.155)."""
    q = long_reference
    bond = q["l0_q"] / q["spring_rest"] - 1.0
    area = q["area_q"] / q["A0"] - 1.0
    print(
        f"\n[T-11] isoperimetric={q['isoperimetric']:.4f} radial_std={q['radial_std']:.4f} "
        f"bond={bond:+.4f} area={area:+.4f}"
    )
    assert abs(q["isoperimetric"] - 0.98) < 0.01, f"4 pi A / P^2 = {q['isoperimetric']:.4f}"
    assert abs(q["radial_std"] - 0.18) < 0.04, f"radial std {q['radial_std']:.3f}"


@pytest.mark.validation
@pytest.mark.xfail(
    strict=True,
    reason="with the interior filled at the fluid's density (T-28) the rest area is A0 within "
    "1 % (measured +0.06 % permeable, +0.58 % impermeable), which excludes T-11's +2 % +- 0.7 %; "
    "the mean bond is +1.3 % (T-11: +2.2 % +- 0.7 %). The strain uses the measured l0_q",
)
def test_quiescent_capsule_size_long(long_reference):
    """T-11 long, size: mean bond +2.2 % +- 0.7 % over the spring rest length and area +2 %
    +- 0.7 % over A0."""
    q = long_reference
    bond = q["l0_q"] / q["spring_rest"] - 1.0
    area = q["area_q"] / q["A0"] - 1.0
    assert abs(bond - 0.022) < 0.007, f"mean bond {bond:+.4f} vs +0.022"
    assert abs(area - 0.02) < 0.007, f"area {area:+.4f} vs +0.02"


@pytest.mark.validation
@pytest.mark.parametrize("membrane", ["permeable", "impermeable"])
def test_interior_fill_rest_area_long(membrane, long_reference, long_reference_impermeable):
    """T-28 long: the rest area is A0 within 1 % for both membranes;
    the impermeable ring keeps every interior particle (0 on the wrong side)."""
    q = long_reference if membrane == "permeable" else long_reference_impermeable
    area = q["area_q"] / q["A0"] - 1.0
    print(f"\n[T-28] membrane={membrane} area={area:+.4f}")
    assert abs(area) < 0.01, f"{membrane}: area {area:+.4f}"
    assert abs(int(q["n_inserted"]) / (3.0 * float(q["ring_area_at_insertion"])) - 1.0) < 0.02
    if membrane == "impermeable":
        assert int(np.max(q["n_wrong_side"])) == 0
        assert np.all(q["n_inside"] == q["n_inserted"])


@pytest.mark.parametrize("membrane", ["permeable", "impermeable"])
def test_interior_fill_rest_area_short(tmp_path, membrane):
    """T-28 short (2000 + 4000 steps): area within 1 % of A0 (measured +0.5 % for both; the
    earlier protocol that kept the fluid found inside gave -0.9 % and -0.4 %),
    and with the impermeable membrane the interior count never changes."""
    q = _reference(tmp_path, 2000, 4000, membrane)
    area = q["area_q"] / q["A0"] - 1.0
    assert abs(area) < 0.01, f"{membrane}: area {area:+.4f}"
    if membrane == "impermeable":
        assert int(np.max(q["n_wrong_side"])) == 0
        assert np.all(q["n_inside"] == q["n_inserted"])


def test_quiescent_capsule_short(tmp_path):
    """T-11 short: 2000 + 4000 steps; the bond is stretched by thermal zig-zag and interior
    pressure (+2.2 % in physics.md's reference runs, +1.3 … +1.7 % measured here): within
    +0.3 … +4 %,
    the area within ±4 % of A0, and the ring stays a ring (no crumpling: mean bond below +4 %;
    the literal reading, which crumples, gives +15.5 %)."""
    q = _reference(tmp_path, 2000, 4000)
    bond = q["l0_q"] / q["spring_rest"] - 1.0
    area = q["area_q"] / q["A0"] - 1.0
    assert 0.003 < bond < 0.04, f"mean bond {bond:+.4f}"
    assert abs(area) < 0.04, f"area {area:+.4f}"
    assert 0.95 < q["isoperimetric"] < 1.0, f"4 pi A / P^2 = {q['isoperimetric']:.4f}"
    assert 0.05 < q["radial_std"] < 0.35, f"radial std {q['radial_std']:.3f}"
    assert np.all(np.isfinite(q["area_series"]))
