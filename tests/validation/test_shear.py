"""T-27: the capsule in simple shear against the Stokes solution of the same capsule
(physics.md §5.6, protocols/shear.py).

The short version runs the quick protocol (the quick study's 32-bead capsule, Dc = 9.6, in a
36 × 24 box; about a minute); the long one the paper's capsule (80 beads, Dc = 24) in a
72 × 48 box at four wall speeds: nine runs and eight Stokes solutions, about half an hour on
one core.
"""

from __future__ import annotations

import json

import pytest

from mechanopore.protocols import shear


def _check(rows, ratio_range: tuple[float, float], tol_angle: float) -> None:
    ds = [r.run.deformation for r in rows]
    assert ds == sorted(ds), f"D must grow with the wall speed: {ds}"
    for r in rows:
        m = r.run
        # the values beside the Stokes reference (listed under "measured values", tests/conftest.py)
        print(
            f"\n[T-27] D={m.deformation:.4f} D_Stokes={r.stokes_deformation:.4f} "
            f"ratio={r.ratio:.3f} angle={m.inclination_deg:.2f} "
            f"Stokes_angle={r.stokes_inclination_deg:.2f} wrong_side={m.wrong_side}"
        )
        assert m.wrong_side == 0, "the impermeable membrane let a particle through"
        assert r.fluid.shear_rate > 0 and r.fluid.shear_rate_err < 0.1 * r.fluid.shear_rate
        # the long axis leans between the flow (0°) and the extensional axis (45°)
        assert 25.0 < m.inclination_deg < 45.0
        lo, hi = ratio_range
        assert lo <= r.ratio <= hi, (m.deformation, r.stokes_deformation)
        assert m.inclination_deg == pytest.approx(r.stokes_inclination_deg, abs=tol_angle)
        # the capsule hinders the shear beside it, in the particles and in the Stokes flow
        assert m.shear_rate < r.fluid.shear_rate and r.stokes_far_rate < r.fluid.shear_rate


def test_shear_quick(tmp_path):
    """Quick version. The particle fluid is strongly shear-thinning (η ∝ γ̇^-0.55), so near the
    capsule, where the rate is higher than in the bulk, it carries less stress than the
    Newtonian fluid of the reference with its bulk viscosity: D may fall below the Stokes value
    but not rise above it, D_particles / D_Stokes in [0.6, 1.1]. The angle within 5°, and the
    capsule slows the flow beside it in both."""
    res = shear.shear_protocol(
        tmp_path,
        list(shear.QUICK_SPEEDS),
        shear.QUICK_SETUP,
        progress=False,
        stokes_options=shear.QUICK_STOKES,
    )
    _check(res.rows, ratio_range=(0.6, 1.1), tol_angle=5.0)
    saved = json.loads((tmp_path / "shear.json").read_text())
    assert len(saved["rows"]) == len(shear.QUICK_SPEEDS)
    assert 0.2 < saved["flow_curve"]["n"] < 1.0  # shear-thinning (physics.md §8.2)


@pytest.fixture(scope="module")
def paper_shear(tmp_path_factory):
    out = tmp_path_factory.mktemp("shear_paper")
    return shear.shear_protocol(out, list(shear.DEFAULT_SPEEDS), shear.FULL_SETUP, progress=False)


@pytest.mark.validation
@pytest.mark.heavy
def test_shear_paper_capsule(paper_shear):
    """The paper's capsule at four wall speeds, with the quick version's bounds and the angle
    within 3° of the Stokes solution."""
    _check(paper_shear.rows, ratio_range=(0.6, 1.1), tol_angle=3.0)


@pytest.mark.validation
@pytest.mark.xfail(
    strict=True,
    reason="measured 2026-12-15: D is 0.73-1.02 of the Stokes solution at the same wall "
    "speed (docs/physics.md §9, T-27); the shear-thinning particle fluid and the ring's "
    "bonded dissipation are not in the Newtonian reference",
)
def test_shear_paper_capsule_within_10_percent(paper_shear):
    """Issue #10's target: D within 10 % of the reference at every wall speed."""
    for r in paper_shear.rows:
        assert r.ratio == pytest.approx(1.0, abs=0.10)
