"""Physics validation of the FDPD engine against docs/physics.md §9 (T-05 … T-22).

Every check comes twice: a short version in the default run (seconds, looser stated tolerance,
shorter averaging) and a long one marked ``validation`` (``pytest -m validation``) with the
tolerance of physics.md §9. Each test prints its measured values as ``[T-xx] ...`` (see them with
``pytest -s``). Parameters are the paper's (a = 50, γ = 45, σ = 3, kBT = 0.1, ρ = 3, Δt = 0.005,
λ = 0.5, I = 0.125, single-weight walls with α = 1) unless a test says otherwise.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from scipy.spatial import cKDTree

import mechanopore._core as core
from mechanopore import geometry
from mechanopore.config import parse_config

validation = pytest.mark.validation

KBT = 0.1
RHO = 3.0
BULK = {
    "channel": {"kind": "periodic", "length": 20.0, "height": 20.0},
    "flow": {"body_force": 0.0},
}


def straight(height: float, force: float) -> dict:
    return {
        "channel": {"kind": "straight", "length": 20.0, "height": height},
        "flow": {"body_force": force},
    }


def report(tid: str, **values) -> None:
    text = ", ".join(
        f"{k}={v:.5g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()
    )
    print(f"\n[{tid}] {text}")


# --------------------------------------------------------------------------------------------
# Measurement helpers
# --------------------------------------------------------------------------------------------


def psi6_local(x: np.ndarray, y: np.ndarray, lx: float, ly: float) -> tuple[float, float]:
    """Mean of the per-particle |ψ6| over the 6 nearest neighbours (periodic box), and |⟨ψ6⟩|.

    ψ6_j = (1/6) Σ_k exp(6iθ_jk), θ_jk the angle of the minimum-image bond j→k.
    """
    box = np.array([lx, ly])
    pos = np.mod(np.column_stack([x, y]), box)
    pos[pos >= box] = 0.0
    tree = cKDTree(pos, boxsize=box)
    _, idx = tree.query(pos, k=7)
    d = pos[idx[:, 1:]] - pos[:, None, :]
    d -= box * np.round(d / box)
    psi = np.exp(6j * np.arctan2(d[..., 1], d[..., 0])).mean(axis=1)
    return float(np.mean(np.abs(psi))), float(np.abs(psi.mean()))


def y_profile(engine, lx: float, ly: float) -> dict:
    """Bin profiles along y (summed over x) from the accumulated fields: density, ⟨v_x⟩, ⟨ω⟩."""
    f = engine.fields()
    nx, ny = f["nx"], f["ny"]
    s = np.asarray(f["sums"]).reshape(f["n_kinds"], 7, nx, ny)[0].sum(axis=1)
    count = s[0]
    dy = ly / ny
    with np.errstate(invalid="ignore", divide="ignore"):
        return {
            "y": (np.arange(ny) + 0.5) * dy,
            "dy": dy,
            "density": count / f["samples"] / (lx * dy),
            "u": s[1] / count,
            "spin": s[5] / count,
            "samples": f["samples"],
        }


def sample_thermo(engine, area: float, steps: int, every: int) -> dict:
    """Run ``steps`` steps, recording thermo every ``every``; returns arrays per quantity."""
    rows = []
    for _ in range(steps // every):
        engine.run(every)
        t = engine.thermo()
        p = (t["kinetic_sum"] + t["virial_sum"]) / (2.0 * area)
        rows.append((t["kin_x"], t["kin_y"], t["kin_rot"], p, t["px"] / t["n"]))
    a = np.array(rows)
    return {k: a[:, i] for i, k in enumerate(["kin_x", "kin_y", "kin_rot", "p", "ubar"])}


def run_bulk(
    make_engine,
    *,
    noise="uniform",
    lam=0.5,
    eq=2000,
    steps=4000,
    every=20,
    psi_every=0,
    threads=1,
    seed=11,
):
    """Periodic 20×20 box at ρ = 3; thermo means and |ψ6| averaged over snapshots."""
    t0 = time.perf_counter()
    e, cfg = make_engine(
        BULK,
        seed=seed,
        threads=threads,
        model={"noise": noise, "lambda": lam},
        soft_steps=2000,
        eq_steps=eq,
    )
    area = geometry.fluid_area(cfg.channel.to_geometry())
    chunk = psi_every or steps
    th, psis = [], []
    for _ in range(steps // chunk):
        th.append(sample_thermo(e, area, chunk, every))
        s = e.snapshot()
        psis.append(psi6_local(s["x"], s["y"], 20.0, 20.0))
    out = {k: np.concatenate([t[k] for t in th]) for k in th[0]}
    means = {k: float(np.mean(v)) for k, v in out.items()}
    means["psi6"] = float(np.mean([p[0] for p in psis]))
    means["psi6_global"] = float(np.mean([p[1] for p in psis]))
    means["samples"] = out["kin_x"].size
    means["wall_s"] = time.perf_counter() - t0
    return means


def quartic_wall_slip(
    prof: dict, height: float, exclude: float = 1.5
) -> tuple[float, float, float]:
    """Quartic fit of the bulk ⟨v_x⟩(y) (bins more than ``exclude`` from both walls),
    extrapolated to the walls: (u(0), u(H), u(H/2)) of the fit."""
    y, u = prof["y"], prof["u"]
    half = 0.5 * prof["dy"]
    keep = (y - half >= exclude - 1e-9) & (y + half <= height - exclude + 1e-9)
    c = np.polynomial.polynomial.polyfit(y[keep] - height / 2, u[keep], 4)
    val = np.polynomial.polynomial.polyval
    return float(val(-height / 2, c)), float(val(height / 2, c)), float(val(0.0, c))


# --------------------------------------------------------------------------------------------
# T-05: noise statistics (Philox known answers + the pair random force through the engine)
# --------------------------------------------------------------------------------------------


def test_philox_known_answer():
    """T-05 (RNG): Philox4x32-10 reproduces the Random123 known-answer vectors exactly."""
    assert list(core.philox4x32_10([0, 0, 0, 0], [0, 0])) == [
        0x6627E8D5,
        0xE169C58D,
        0xBC57AC4C,
        0x9B00DBD8,
    ]
    assert list(core.philox4x32_10([0xFFFFFFFF] * 4, [0xFFFFFFFF] * 2)) == [
        0x408F276D,
        0x41C83B0E,
        0xA20BC7C6,
        0x6D5451FD,
    ]
    assert list(
        core.philox4x32_10(
            [0x243F6A88, 0x85A308D3, 0x13198A2E, 0x03707344], [0xA4093822, 0x299F31D0]
        )
    ) == [0xD16CFE09, 0x94FDCCEB, 0x5001E420, 0x24126EA1]


PAIR_R = (0.25, 0.5, 0.75)


def pair_noise_stats(noise: str, steps: int, seed: int = 7) -> dict:
    """Random pair forces of 64 frozen, isolated pairs (a = 0, v = ω = 0).

    Particles get m = I = 1e12, so over the run they neither move (< 1e-12) nor pick up velocity
    (friction forces < 1e-9 against noise forces ~ 20): each step's stored force is the random
    force F^S of that step. Pairs sit on an 8×8 grid (spacing 2.5 > rc, so they are isolated),
    random orientation, separations 0.25, 0.5, 0.75 (Γ = 0.75, 0.5, 0.25).
    """
    cfg = parse_config(BULK)
    md = cfg.engine_model(seed=seed)
    md["pairs"][0]["a"] = 0.0
    md.update(mass=1e12, inertia=1e12, noise=noise)
    rng = np.random.default_rng(seed)
    k = 8
    g = (np.arange(k) + 0.5) * (20.0 / k)
    cx, cy = (a.ravel() for a in np.meshgrid(g, g))
    npair = cx.size
    theta = rng.uniform(0.0, 2.0 * np.pi, npair)
    r = np.resize(np.array(PAIR_R), npair)
    ex, ey = np.cos(theta), np.sin(theta)
    x = np.concatenate([cx + 0.5 * r * ex, cx - 0.5 * r * ex])
    y = np.concatenate([cy + 0.5 * r * ey, cy - 0.5 * r * ey])
    n = x.size
    z = np.zeros(n)
    e = core.Engine(
        json.dumps(md),
        x,
        y,
        z,
        z,
        z.copy(),
        np.arange(n, dtype=np.uint32),
        np.zeros(n, dtype=np.uint8),
        step=0,
        threads=1,
    )
    fpar = np.empty((steps, npair))
    fperp = np.empty((steps, npair))
    mom_err = torque_err = 0.0
    for s in range(steps):
        e.run(1)
        snap = e.snapshot()
        o = np.argsort(snap["id"])
        fx, fy, tq = snap["fx"][o], snap["fy"][o], snap["torque"][o]
        dx = snap["x"][o][:npair] - snap["x"][o][npair:]
        dy = snap["y"][o][:npair] - snap["y"][o][npair:]
        fix, fiy = fx[:npair], fy[:npair]
        fpar[s] = fix * ex + fiy * ey
        fperp[s] = -fix * ey + fiy * ex
        scale = np.max(np.abs(fx)) + np.max(np.abs(fy))
        mom_err = max(
            mom_err, float(np.max(np.abs(fix + fx[npair:]) + np.abs(fiy + fy[npair:]))) / scale
        )
        expect = -0.5 * (dx * fiy - dy * fix)
        torque_err = max(
            torque_err,
            float(np.max(np.abs(tq[:npair] - expect) + np.abs(tq[npair:] - expect))) / scale,
        )
    out = {
        "draws": fpar.size,
        "mom_err": mom_err,
        "torque_err": torque_err,
        "precision": md["pair_precision"],
    }
    sigma2_dt = 2.0 * KBT * 45.0 / md["dt"]
    for rr in PAIR_R:
        sel = np.isclose(r, rr)
        var_target = sigma2_dt * (1.0 - rr) ** 2
        a, b = fpar[:, sel].ravel(), fperp[:, sel].ravel()
        out[rr] = {
            "var_par": float(np.mean(a * a) / var_target),
            "var_perp": float(np.mean(b * b) / var_target),
            "corr": float(np.mean(a * b) / var_target),
            "mean_par": float(np.mean(a) / math.sqrt(var_target)),
            "mean_perp": float(np.mean(b) / math.sqrt(var_target)),
        }
    # step-to-step correlation and kurtosis on the normalised longitudinal noise
    norm = fpar / np.sqrt(sigma2_dt * (1.0 - r) ** 2)
    out["lag1"] = float(np.mean(norm[1:] * norm[:-1]))
    out["kurtosis"] = float(np.mean(norm**4) / np.mean(norm**2) ** 2)
    return out


def check_pair_noise(noise: str, steps: int, tol: float) -> None:
    t0 = time.perf_counter()
    st = pair_noise_stats(noise, steps)
    wall = time.perf_counter() - t0
    for rr in PAIR_R:
        report("T-05", noise=noise, r=rr, **st[rr])
    report(
        "T-05",
        noise=noise,
        draws=st["draws"],
        lag1=st["lag1"],
        kurtosis=st["kurtosis"],
        mom_err=st["mom_err"],
        torque_err=st["torque_err"],
        wall_s=wall,
    )
    # F_ji = −F_ij (the pair shares ξ1, ξ2: exact, the one f32 or f64 force is added with
    # both signs) and τ_i = τ_j = −½ r_ij × F_ij to the round-off of the pair arithmetic: the
    # kernel's torque comes from its own r_ij, rounded to f32 in mixed precision (ε = 6e-8, a
    # few ulps of it; measured 3.1e-8 and 3.8e-8), f64 in double
    assert st["mom_err"] < 1e-12
    assert st["torque_err"] < (1e-6 if st["precision"] == "mixed" else 1e-12)
    for rr in PAIR_R:
        s = st[rr]
        assert abs(s["var_par"] - 1.0) < tol, (rr, s)
        assert abs(s["var_perp"] - 1.0) < tol, (rr, s)
        assert abs(s["corr"]) < tol, (rr, s)
        assert abs(s["mean_par"]) < tol and abs(s["mean_perp"]) < tol, (rr, s)
    assert abs(st["lag1"]) < tol
    # the configured distribution is the one drawn: kurtosis 1.8 (uniform) or 3 (gaussian)
    kurt = {"uniform": 1.8, "gaussian": 3.0}[noise]
    assert abs(st["kurtosis"] - kurt) < 0.1


def test_pair_noise_statistics_short():
    """T-05 short: 64 frozen pairs × 1500 steps (0.96×10⁵ draws, uniform noise): var(F^S·e) and
    var(F^S·e⊥) = σ²Γ²/Δt for Γ = 0.75, 0.5, 0.25, zero cross-correlation, mean and lag-1
    correlation; ±2 % (statistical error ≈ 0.5 % per group); momentum and torque rule to 1e-12."""
    check_pair_noise("uniform", 1500, 0.02)


@validation
@pytest.mark.parametrize("noise", ["uniform", "gaussian"])
def test_pair_noise_statistics(noise):
    """T-05: as the short test, 64 pairs × 15625 steps = 10⁶ draws per noise kind; ±1 %."""
    check_pair_noise(noise, 15625, 0.01)


# --------------------------------------------------------------------------------------------
# T-06, T-07, T-08, T-09: bulk periodic box
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def bulk_short(make_engine):
    return run_bulk(make_engine, eq=2000, steps=4000, every=20)


@pytest.fixture(scope="module", params=["uniform", "gaussian"])
def bulk_long(make_engine, request):
    res = run_bulk(
        make_engine,
        noise=request.param,
        eq=20000,
        steps=40000,
        every=100,
        psi_every=5000,
        threads=2,
    )
    res["noise"] = request.param
    return res


def test_equipartition_short(bulk_short):
    """T-06 short: periodic 20×20, ρ = 3, λ = 0.5, uniform noise; 2000 steps equilibration
    (after the soft start), 4000 steps sampled every 20: m⟨v_x²⟩, m⟨v_y²⟩, I⟨ω²⟩ = 0.100 ± 3 %."""
    b = bulk_short
    report(
        "T-06 short", kin_x=b["kin_x"], kin_y=b["kin_y"], kin_rot=b["kin_rot"], wall_s=b["wall_s"]
    )
    for k in ("kin_x", "kin_y", "kin_rot"):
        assert b[k] == pytest.approx(KBT, rel=0.03), k


@validation
def test_equipartition(bulk_long):
    """T-06: as short, 2×10⁴ steps equilibration + 4×10⁴ sampled every 100, uniform and
    gaussian noise: m⟨v_x²⟩ = m⟨v_y²⟩ = I⟨ω²⟩ = 0.100 ± 1 %."""
    b = bulk_long
    report(
        "T-06",
        noise=b["noise"],
        kin_x=b["kin_x"],
        kin_y=b["kin_y"],
        kin_rot=b["kin_rot"],
        wall_s=b["wall_s"],
    )
    for k in ("kin_x", "kin_y", "kin_rot"):
        assert b[k] == pytest.approx(KBT, rel=0.01), k


def test_lambda_065_cools_short(make_engine, bulk_short):
    """T-07 short: λ = 0.65, otherwise as T-06 short: the translational temperature
    (m⟨v_x²⟩ + m⟨v_y²⟩)/2 is below the λ = 0.5 value minus 1 % (expected ≈ −2.7 %)."""
    b = run_bulk(make_engine, lam=0.65, eq=2000, steps=4000, every=20)
    t65 = 0.5 * (b["kin_x"] + b["kin_y"])
    t50 = 0.5 * (bulk_short["kin_x"] + bulk_short["kin_y"])
    report(
        "T-07 short",
        kbt_065=t65,
        kbt_050=t50,
        rel=t65 / t50 - 1.0,
        kin_rot=b["kin_rot"],
        wall_s=b["wall_s"],
    )
    assert t65 < 0.99 * t50


@validation
def test_lambda_065(make_engine):
    """T-07: λ = 0.65, 2×10⁴ + 4×10⁴ steps sampled every 100: m⟨v_x²⟩ and m⟨v_y²⟩ = 0.097 ± 1 %
    (physics.md §3 table: 0.0973, 0.0972); I⟨ω²⟩ = 0.0980 ± 1 % (table value)."""
    b = run_bulk(make_engine, lam=0.65, eq=20000, steps=40000, every=100, threads=2)
    report("T-07", kin_x=b["kin_x"], kin_y=b["kin_y"], kin_rot=b["kin_rot"], wall_s=b["wall_s"])
    assert b["kin_x"] == pytest.approx(0.097, rel=0.01)
    assert b["kin_y"] == pytest.approx(0.097, rel=0.01)
    assert b["kin_rot"] == pytest.approx(0.098, rel=0.01)


def test_eos_short(bulk_short):
    """T-08 short: virial pressure p = (Σ m v² + Σ r·F^C)/(2A) of the T-06 short run
    = 54.9 ± 3."""
    report("T-08 short", p=bulk_short["p"])
    assert bulk_short["p"] == pytest.approx(54.9, abs=3.0)


@validation
def test_eos(bulk_long):
    """T-08: virial pressure of the T-06 runs (both noise kinds) = 54.9 ± 1.5."""
    report("T-08", noise=bulk_long["noise"], p=bulk_long["p"])
    assert bulk_long["p"] == pytest.approx(54.9, abs=1.5)


def test_structure_short(bulk_short):
    """T-09 short: final frame of the T-06 short run (random start, 30 τ): local |ψ6|
    (6 nearest neighbours, periodic cKDTree) = 0.26 ± 0.05; no crystal: the box-averaged
    |⟨ψ6⟩| < 0.2 (a crystal spanning the box gives > 0.5; this liquid builds up a weak box-scale
    orientational correlation of 0.07-0.10 over 100-600 τ, measured)."""
    report("T-09 short", psi6=bulk_short["psi6"], psi6_global=bulk_short["psi6_global"])
    assert bulk_short["psi6"] == pytest.approx(0.26, abs=0.05)
    assert bulk_short["psi6_global"] < 0.2


@validation
def test_structure(bulk_long):
    """T-09: mean over 8 frames (every 5000 steps) of the T-06 runs: local |ψ6| = 0.26 ± 0.05,
    |⟨ψ6⟩| < 0.2 (liquid, no crystallisation over 300 τ; see the short test)."""
    report(
        "T-09",
        noise=bulk_long["noise"],
        psi6=bulk_long["psi6"],
        psi6_global=bulk_long["psi6_global"],
    )
    assert bulk_long["psi6"] == pytest.approx(0.26, abs=0.05)
    assert bulk_long["psi6_global"] < 0.2


# --------------------------------------------------------------------------------------------
# Channel flows: T-14 (no-slip), T-15/16/18 (Poiseuille), T-17 (near-wall density)
# --------------------------------------------------------------------------------------------


def channel_run(make_engine, height, force, *, dev, steps, ny, every=10, threads=1, seed=3):
    """Straight channel Lx = 20: soft start, ``dev`` steps, then ``steps`` sampled (fields every
    ``every`` steps on 1 × ny bins; thermo every 100 for ū(t)). Crossings counted after the soft
    start only."""
    t0 = time.perf_counter()
    e, cfg = make_engine(straight(height, force), seed=seed, threads=threads, soft_steps=2000)
    soft_crossings = e.thermo()["wall_crossings"]
    dev_ubar = []
    for _ in range(dev // 1000):
        e.run(1000)
        dev_ubar.append(e.thermo()["px"] / e.thermo()["n"])
    e.enable_fields(1, ny, every)
    area = geometry.fluid_area(cfg.channel.to_geometry())
    th = sample_thermo(e, area, steps, 100)
    prof = y_profile(e, 20.0, height)
    t = e.thermo()
    return {
        "prof": prof,
        "ubar_t": th["ubar"],
        "dev_ubar": np.array(dev_ubar),
        "kin_y": float(np.mean(th["kin_y"])),
        "n": t["n"],
        "crossings": t["wall_crossings"] - soft_crossings,
        "soft_crossings": soft_crossings,
        "particle_steps": t["n"] * (dev + steps),
        "wall_s": time.perf_counter() - t0,
    }


def check_no_slip(run, height, tol, tid):
    """Primary: quartic fit of the profile folded about the centreline (u(y) and u(H − y)
    averaged; the flow is mirror-symmetric), |u_wall|/u_centre < ``tol``. Each wall separately
    (unfolded quartic) must stay below 2 ``tol`` (catches a one-sided wall error; the per-wall
    scatter between seeds is ≈ 1.3 % in the long run)."""
    u0, uh, uc = quartic_wall_slip(run["prof"], height)
    folded = dict(run["prof"], u=0.5 * (run["prof"]["u"] + run["prof"]["u"][::-1]))
    fw, _, fc = quartic_wall_slip(folded, height)
    report(
        tid,
        ratio_folded=fw / fc,
        ratio_bottom=u0 / uc,
        ratio_top=uh / uc,
        u_centre=fc,
        kin_y=run["kin_y"],
        wall_s=run["wall_s"],
    )
    assert fc > 0
    assert abs(fw) / fc < tol
    assert abs(u0) / uc < 2 * tol
    assert abs(uh) / uc < 2 * tol


def test_no_slip_short(make_engine):
    """T-14 short: straight channel 20 × 20, f = 0.12, α = 1 (single weight); 10⁴ steps
    development, 6000 sampled (fields every 10, 0.5-rc bins). Quartic fit to the bulk profile
    (bins more than 1.5 rc from the walls) extrapolated to y = 0 and H: |u_wall|/u_centre < 8 %
    (folded profile; each wall < 16 %)."""
    run = channel_run(make_engine, 20.0, 0.12, dev=10000, steps=6000, ny=40)
    check_no_slip(run, 20.0, 0.08, "T-14 short")


@validation
def test_no_slip(make_engine):
    """T-14: as short with 2×10⁴ steps development + 4×10⁴ sampled: |u_wall|/u_centre < 3 %
    (folded profile; each wall < 6 %; physics.md §4.6: +0.9 %, u_centre 1.73)."""
    run = channel_run(make_engine, 20.0, 0.12, dev=20000, steps=40000, ny=40, threads=2)
    check_no_slip(run, 20.0, 0.03, "T-14")


@pytest.fixture(scope="module")
def poiseuille_short(make_engine):
    return channel_run(make_engine, 40.0, 0.06, dev=4000, steps=4000, ny=20)


@pytest.fixture(scope="module")
def poiseuille_long(make_engine):
    """Straight 20 × 40, f = 0.06: 10⁵ steps development from rest (ū(t) relaxes with a time
    constant of ≈ 10⁴ steps), then 6×10⁴ steps sampled on 0.5-rc bins."""
    return channel_run(make_engine, 40.0, 0.06, dev=100000, steps=60000, ny=80, threads=2)


def centre_velocity(prof, height, half_width=1.0):
    sel = np.abs(prof["y"] - height / 2) < half_width
    w = prof["density"][sel]
    return float(np.sum(w * prof["u"][sel]) / np.sum(w))


def test_poiseuille_short(poiseuille_short):
    """T-15 short: 20 × 40, f = 0.06, 4000 steps from rest + 4000 sampled, 2-rc bins: ū > 0;
    the profile is symmetric (|u(y) − u(H−y)| < 0.1 u_max + 0.05 per bin pair) and the folded
    profile increases from the wall to the centre (each bin ≥ the next outer one − 0.05)."""
    run = poiseuille_short
    u = run["prof"]["u"]
    fold = 0.5 * (u + u[::-1])[: u.size // 2]
    asym = float(np.max(np.abs(u - u[::-1])))
    ubar = float(np.mean(run["ubar_t"]))
    report(
        "T-15 short",
        ubar=ubar,
        u_max=float(u.max()),
        asym=asym,
        fold=np.array2string(fold, precision=3),
        wall_s=run["wall_s"],
    )
    assert ubar > 0
    assert asym < 0.1 * u.max() + 0.05
    assert np.all(np.diff(fold) > -0.05)
    assert fold[-1] > fold[0] + 0.1


@validation
def test_poiseuille(poiseuille_long):
    """T-15: u_centre (density-weighted mean of the bins within 1 rc of the centreline)
    = 3.23 ± 7 % and ū = 2.49 ± 7 % (physics.md §8.3). Convergence: the last two 10⁴-step
    development blocks differ by < 1 %, and ū of the two halves of the sampling window by < 2 %."""
    run = poiseuille_long
    prof = run["prof"]
    uc = centre_velocity(prof, 40.0)
    ubar = float(np.mean(run["ubar_t"]))
    halves = np.array_split(run["ubar_t"], 2)
    drift = float(np.mean(halves[1]) / np.mean(halves[0]) - 1.0)
    blocks = run["dev_ubar"].reshape(-1, 10).mean(axis=1)
    dev_change = float(blocks[-1] / blocks[-2] - 1.0)
    report(
        "T-15",
        u_centre=uc,
        ubar=ubar,
        ratio=ubar / uc,
        drift_halves=drift,
        dev_last_block_change=dev_change,
        dev_blocks=np.array2string(blocks, precision=3),
        wall_s=run["wall_s"],
    )
    assert abs(dev_change) < 0.01
    assert abs(drift) < 0.02
    assert uc == pytest.approx(3.23, rel=0.07)
    assert ubar == pytest.approx(2.49, rel=0.07)


def spin_vs_vorticity(prof, height, exclude, min_shear):
    """Bins more than ``exclude`` from the walls with |du/dy| > ``min_shear`` (central
    differences): ω, −½ du/dy and their ratio."""
    y, u, w = prof["y"], prof["u"], prof["spin"]
    dudy = np.gradient(u, prof["dy"])
    sel = (y > exclude) & (y < height - exclude) & (np.abs(dudy) > min_shear)
    sel[[0, -1]] = False
    target = -0.5 * dudy[sel]
    return y[sel], w[sel], target


def test_spin_half_vorticity_short(poiseuille_short):
    """T-16 short: T-15 short run (developing flow, 2-rc bins), bins beyond 2 rc from the walls
    with |du/dy| > 0.02: least-squares ratio ω/(−½ du/dy) = 1 ± 25 %."""
    y, w, t = spin_vs_vorticity(poiseuille_short["prof"], 40.0, 2.0, 0.02)
    ratio = float(np.dot(w, t) / np.dot(t, t))
    report("T-16 short", bins=y.size, ratio=ratio)
    assert y.size >= 4
    assert ratio == pytest.approx(1.0, abs=0.25)


@validation
def test_spin_half_vorticity(poiseuille_long):
    """T-16: T-15 run, 0.5-rc bins more than 2 rc from the walls with |du/dy| > 0.05: the
    least-squares ratio ω/(−½ du/dy) = 1 ± 10 %, and every such bin within ± 10 % + 0.005."""
    y, w, t = spin_vs_vorticity(poiseuille_long["prof"], 40.0, 2.0, 0.05)
    ratio = float(np.dot(w, t) / np.dot(t, t))
    worst = float(np.max(np.abs(w - t) - 0.1 * np.abs(t)))
    report(
        "T-16",
        bins=y.size,
        ratio=ratio,
        worst_excess=worst,
        bin_ratios=np.array2string(w / t, precision=3),
    )
    assert y.size >= 10
    assert ratio == pytest.approx(1.0, abs=0.10)
    assert worst < 0.005


def check_crossings(run, tid):
    rate = run["crossings"] / run["particle_steps"]
    report(
        tid,
        crossings=run["crossings"],
        particle_steps=run["particle_steps"],
        rate=rate,
        soft_start_crossings=run["soft_crossings"],
    )
    assert rate < 1e-6


def test_wall_crossings_short(poiseuille_short):
    """T-18 short: T-15 short run at Δt = 0.005 (after the soft start): crossings per
    particle-step < 1e-6."""
    check_crossings(poiseuille_short, "T-18 short")


@validation
def test_wall_crossings(poiseuille_long):
    """T-18: T-15 run (1.6×10⁵ steps × 2400 particles): crossings per particle-step < 1e-6."""
    check_crossings(poiseuille_long, "T-18")


NEAR_WALL = np.array([2.70, 3.20, 1.80, 3.71, 3.27, 2.53])


def test_near_wall_density_short(make_engine):
    """T-17 short: straight 20 × 20, f = 0, 2000 + 4000 steps, 0.5-rc bins folded over both
    walls: layering exists, i.e. the first 6 bins (3 rc) deviate from ρ = 3 by > 0.3 somewhere."""
    run = channel_run(make_engine, 20.0, 0.0, dev=2000, steps=4000, ny=40)
    both = 0.5 * (run["prof"]["density"] + run["prof"]["density"][::-1])
    report(
        "T-17 short",
        bins=np.array2string(both[:6], precision=3),
        centre=float(both[8:20].mean()),
        wall_s=run["wall_s"],
    )
    assert np.max(np.abs(both[:6] - RHO)) > 0.3


@validation
def test_near_wall_density(make_engine):
    """T-17: straight 20 × 20, f = 0; the 0.5-rc bins from the wall (folded over both walls)
    are 2.70, 3.20, 1.80, 3.71, 3.27, 2.53 ± 0.3 (physics.md §4.6).

    The near-wall structure relaxes very slowly (self-diffusion ≈ 5×10⁻⁴): after a random start
    the layering grows for ≈ 3×10⁴ steps and then stays in a seed-dependent state (third bin
    1.5-2.0 between seeds). So: 4 seeds, each 3×10⁴ steps equilibration + 3×10⁴ sampled (fields
    every 10); the seed mean is compared with the expectation."""
    t0 = time.perf_counter()
    per_seed = []
    for seed in (3, 4, 5, 6):
        e, _ = make_engine(
            straight(20.0, 0.0), seed=seed, threads=2, soft_steps=2000, eq_steps=30000
        )
        e.enable_fields(1, 40, 10)
        e.run(30000)
        rho = y_profile(e, 20.0, 20.0)["density"]
        per_seed.append(0.5 * (rho + rho[::-1])[:6])
    per_seed = np.array(per_seed)
    both = per_seed.mean(axis=0)
    sem = per_seed.std(axis=0, ddof=1) / math.sqrt(per_seed.shape[0])
    report(
        "T-17",
        bins=np.array2string(both, precision=3),
        diff=np.array2string(both - NEAR_WALL, precision=3),
        sem=np.array2string(sem, precision=3),
        per_seed=np.array2string(per_seed, precision=2),
        wall_s=time.perf_counter() - t0,
    )
    assert np.all(np.abs(both - NEAR_WALL) < 0.3)


# --------------------------------------------------------------------------------------------
# T-22 mass balance, and determinism
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("channel", "expected"),
    [
        ({"kind": "constriction", "constriction_width": 12.0}, 28440),
        ({"kind": "straight", "length": 300.0, "height": 40.0}, 36000),
    ],
)
def test_mass_balance(channel, expected):
    """T-22: fill_fluid at ρ = 3 gives exactly 28440 particles for the W = 12 constriction and
    36000 for the straight 300 × 40 channel; every particle is on the fluid side of every wall
    and the engine accepts the state."""
    cfg = parse_config({"channel": channel})
    pos = geometry.fill_fluid(cfg.channel.to_geometry(), RHO, np.random.default_rng(22))
    assert pos.shape == (expected, 2)
    n = pos.shape[0]
    z = np.zeros(n)
    e = core.Engine(
        json.dumps(cfg.engine_model(seed=1)),
        np.ascontiguousarray(pos[:, 0]),
        np.ascontiguousarray(pos[:, 1]),
        z,
        z.copy(),
        z.copy(),
        np.arange(n, dtype=np.uint32),
        np.zeros(n, dtype=np.uint8),
    )
    assert e.n == expected
    dmin = min(min(e.wall_distances(float(px), float(py))) for px, py in pos)
    report("T-22", kind=channel["kind"], n=n, min_wall_distance=dmin)
    assert dmin >= 0.0


def _sorted_state(engine) -> dict:
    s = engine.snapshot()
    o = np.argsort(s["id"])
    return {k: s[k][o] for k in ("x", "y", "vx", "vy", "spin", "fx", "fy", "torque", "id")}


def test_determinism_threads_and_seed(make_engine):
    """Bitwise determinism: straight 20 × 20, f = 0.12 (pairs, walls, crossings, sorting):
    after 200 soft-start steps + 100 steps at Δt = 0.005 the states (sorted by id) of the same
    seed on 1 and 2 threads are identical; a different noise seed from the same initial state
    differs."""
    cfg = straight(20.0, 0.12)
    states = []
    for threads, model in ((1, None), (2, None), (1, {"seed": 99})):
        e, _ = make_engine(cfg, seed=5, threads=threads, model=model, soft_steps=200)
        e.run(100)
        states.append(_sorted_state(e))
    a, b, c = states
    for k in a:
        assert np.array_equal(a[k], b[k]), k
    assert not np.array_equal(a["x"], c["x"])
    assert not np.array_equal(a["vx"], c["vx"])
