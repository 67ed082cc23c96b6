"""The standard-DPD mode against LAMMPS ``pair_style dpd`` (issue 11, §4; physics.md §9, T-29).

System: a periodic 30 × 30 box at ρ = 3 (N = 2700) with the paper's constants (a = 50, γ = 45,
kBT = 0.1, rc = 1, m = 1, Δt = 0.005); the engine in its standard-DPD mode (γ⊥ = 0, spins off:
the central-only Groot–Warren kernel, physics.md §2.2, with its default uniform noise and pair
precision), LAMMPS with its own deck ``lammps/dpd_rdf.lmp`` (``pair_style dpd``, ``fix nve`` —
velocity Verlet — and ``fix enforce2d``, Gaussian noise). The constants passed to LAMMPS are
read from the engine's model dict.

Method: the same protocol in both codes, five independent starts each: uniform random positions,
Maxwell velocities, 1000 steps at Δt = 0.0005 (the soft start of ``conftest.build_engine``),
20 000 unsampled steps (100 τ) at Δt, then 10 000 sampled steps (50 τ): the pressure and the
kinetic temperature every 20 steps, g(r) every 100 steps (150 bins of 0.01 on [0, 1.5], both
normalised as LAMMPS's ``compute rdf``: 2 n_pairs / (N (N − 1) · ring area / A)). The pressure is
the virial one of physics.md §8.1, (Σ m v² + Σ r·F^C)/(2A). LAMMPS's own ``press`` also holds the
virial of the dissipative and random forces; the deck writes the pair sums of the conservative
force and energy, from which the same §8.1 pressure is rebuilt (``lammps/dpd_rdf.lmp`` explains
how), and the full one is printed beside it. The temperature is Σ m v²/(2N − 2) in both.

Errors: at these constants the fluid is nearly arrested. Measured with the engine before this
test, 100 τ after a random start, the mean squared displacement is 0.025 rc² after 5 τ (the
cage) and only 0.23 rc² after 200 τ; the conservative energy and the pressure still drift over
hundreds of τ (in both codes). Blocks within one run are then not independent: the five starts'
means of the pressure scatter about four times more than ten blocks within each run suggest
(printed). The blocks of ``block_mean_error`` are therefore the five runs, each started afresh,
and the two codes are compared at the same age after the same start.

Tolerances, from these errors only: the pressure and the temperature within 3 combined standard
errors; g(r) bin by bin over r in [0.3, 1.5] by Welch's t-test, each bin's p-value above
1 % / (number of bins) (Bonferroni: at most a 1 % chance that some bin fails when the codes
agree); the first peak (r ≈ 0.52) and the highest (r ≈ 0.92): positions within one bin, heights
within 3 combined standard errors.

Time step: Δt = 0.005, the paper's and the engine's default. LAMMPS keeps kBT there: before this
test, with the deck's protocol (a random start relaxed 100 τ), T = 0.1000–0.1002 over four 200-τ
runs at Δt = 0.005, and 0.0994–0.1007 in 10-τ blocks from 20 to 200 τ at Δt = 0.002. The 4 %
excess (T ≈ 0.104) quoted for the LAMMPS benchmark is the heat of the overlapping random start,
still leaving 1500 steps after it (measured 0.1033 over steps 1500–3500, 0.1009 over 3500–5500,
0.0998–0.1007 in 2000-step blocks after that): no time-step artefact to avoid at this Δt.

Cost: about 85 s for LAMMPS and 35 s for the engine on one core (2 min in all). Skipped when no
LAMMPS with ``pair_style dpd`` is found (``mechanopore.bench.lammps_binary``:
$MECHANOPORE_LAMMPS_BINARY, or the one the benchmark's runner installs). Each test prints its
values as ``[lammps] ...``.
"""

from __future__ import annotations

import math
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats
from scipy.spatial import cKDTree

from mechanopore import geometry
from mechanopore.analysis.stats import block_mean_error, block_means
from mechanopore.bench import lammps_binary, lammps_env
from mechanopore.config import parse_config

validation = pytest.mark.validation

DECK = Path(__file__).parent / "lammps" / "dpd_rdf.lmp"
L = 30.0
STANDARD_DPD = {
    "channel": {"kind": "periodic", "length": L, "height": L},
    "flow": {"body_force": 0.0},
    "fluid": {"gamma_perp": 0.0},
    "integrator": {"spin": False},
}
SEEDS = (1, 2, 3, 4, 5)
SOFT_DT, SOFT_STEPS = 0.0005, 1000  # conftest.build_engine's soft start
EQ_STEPS = 20_000
SAMPLE_STEPS = 10_000
EVERY = 20
RDF_EVERY = 100
RDF_BINS, RDF_CUT = 150, 1.5
R_RANGE = (0.3, 1.5)
FAMILY_ALPHA = 0.01


def pair_distribution(x: np.ndarray, y: np.ndarray, lx: float, ly: float) -> np.ndarray:
    """g(r) of one periodic 2D frame on ``RDF_BINS`` bins of [0, ``RDF_CUT``], normalised as
    LAMMPS's ``compute rdf``: 2 n_pairs(bin) / (N (N − 1) π (r₂² − r₁²) / A)."""
    box = np.array([lx, ly])
    pos = np.mod(np.column_stack([x, y]), box)
    pos[pos >= box] = 0.0
    pairs = cKDTree(pos, boxsize=box).query_pairs(RDF_CUT, output_type="ndarray")
    d = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    d -= box * np.round(d / box)
    edges = np.linspace(0.0, RDF_CUT, RDF_BINS + 1)
    count, _ = np.histogram(np.hypot(d[:, 0], d[:, 1]), edges)
    n = len(pos)
    return 2.0 * count / (n * (n - 1) * np.pi * np.diff(edges**2) / (lx * ly))


def _model() -> tuple[dict, float, float]:
    cfg = parse_config(STANDARD_DPD)
    md = cfg.engine_model(seed=1)
    pair = md["pairs"][0]
    assert pair["gamma_perp"] == 0.0 and not md["spin"], "not the standard-DPD mode"
    assert md["mass"] == 1.0 and md["periodic_y"]
    return md, cfg.system.density, geometry.fluid_area(cfg.channel.to_geometry())


def _find_lammps() -> Path:
    lmp = lammps_binary()
    if lmp is None:
        pytest.skip(
            "LAMMPS not found: set MECHANOPORE_LAMMPS_BINARY to an lmp executable, or install "
            "the benchmark's one with shared/bench/lammps/run.sh (make bench)"
        )
    try:
        out = subprocess.run(
            [str(lmp), "-h"], capture_output=True, text=True, env=lammps_env(lmp), timeout=60
        ).stdout
    except (OSError, subprocess.TimeoutExpired) as err:
        pytest.skip(f"LAMMPS at {lmp} does not start: {err}")
    styles = out.split("* Pair styles:", 1)[-1].split("\n* ", 1)[0].split()
    if "dpd" not in styles:
        pytest.skip(f"LAMMPS at {lmp} has no pair_style dpd (the DPD-BASIC package)")
    return lmp


def _lammps_run(lmp: Path, workdir: Path, seed: int) -> dict[str, np.ndarray]:
    md, rho, area = _model()
    pair = md["pairs"][0]
    var = {
        "Lx": md["lx"],
        "Ly": md["ly"],
        "rho": rho,
        "kT": md["kbt"],
        "rc": pair["r_cut"],
        "a": pair["a"],
        "gamma": pair["gamma_par"],
        "dtsoft": SOFT_DT,
        "nsoft": SOFT_STEPS,
        "dt": md["dt"],
        "nequil": EQ_STEPS,
        "nsample": SAMPLE_STEPS,
        "every": EVERY,
        "rdfevery": RDF_EVERY,
        "rdfbins": RDF_BINS,
        "rdfcut": RDF_CUT,
        "seed": seed,
    }
    args = [str(lmp), "-in", str(DECK), "-screen", "none", "-log", "log.lammps", "-nocite"]
    for k, v in var.items():
        args += ["-var", k, repr(v)]
    workdir.mkdir(parents=True)
    proc = subprocess.run(
        args, cwd=workdir, env=lammps_env(lmp), capture_output=True, text=True, timeout=900
    )
    if proc.returncode != 0:
        log = workdir / "log.lammps"
        tail = log.read_text()[-2000:] if log.exists() else proc.stderr[-2000:]
        pytest.fail(f"LAMMPS failed (exit {proc.returncode}):\n{tail}")
    th = np.loadtxt(workdir / "thermo.dat", comments="#", ndmin=2)
    th = th[th[:, 0] > 0]  # the engine samples after each block of EVERY steps, not at step 0
    assert len(th) == SAMPLE_STEPS // EVERY
    temp, press, press_vir, sum_force, sum_energy = th[:, 1:].T
    kinetic = 2.0 * area * (press - press_vir)  # Σ m v²
    virial_c = pair["r_cut"] * sum_force - 2.0 * sum_energy  # Σ r·F^C
    lines = [ln.split() for ln in (workdir / "rdf.dat").read_text().splitlines()]
    rows = [ln for ln in lines if ln and not ln[0].startswith("#")]
    assert len(rows) == RDF_BINS + 1 and int(rows[0][1]) == RDF_BINS, "one g(r) block expected"
    rdf = np.array(rows[1:], dtype=float)
    return {
        "temp": temp,
        "p": (kinetic + virial_c) / (2.0 * area),
        "p_full": press,
        "r": rdf[:, 1],
        "g": rdf[:, 2],
    }


def _engine_run(make_engine, seed: int) -> dict[str, np.ndarray]:
    md, _, area = _model()
    e, _ = make_engine(STANDARD_DPD, seed=seed, soft_steps=SOFT_STEPS, eq_steps=EQ_STEPS)
    assert e.n == round(3.0 * L * L)
    temp, p, frames = [], [], []
    for i in range(1, SAMPLE_STEPS // EVERY + 1):
        e.run(EVERY)
        t = e.thermo()
        temp.append(t["kinetic_sum"] / (2 * t["n"] - 2))
        p.append((t["kinetic_sum"] + t["virial_sum"]) / (2.0 * area))
        if (i * EVERY) % RDF_EVERY == 0:
            s = e.snapshot()
            frames.append(pair_distribution(s["x"], s["y"], md["lx"], md["ly"]))
    r = (np.arange(RDF_BINS) + 0.5) * RDF_CUT / RDF_BINS
    return {"temp": np.array(temp), "p": np.array(p), "r": r, "g": np.mean(frames, axis=0)}


@pytest.fixture(scope="module")
def runs(make_engine, tmp_path_factory):
    lmp = _find_lammps()
    base = tmp_path_factory.mktemp("lammps")
    out, wall = {}, {}
    t0 = time.perf_counter()
    out["lammps"] = [_lammps_run(lmp, base / f"seed{s}", s) for s in SEEDS]
    wall["lammps"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    out["engine"] = [_engine_run(make_engine, s) for s in SEEDS]
    wall["engine"] = time.perf_counter() - t0
    print(
        f"\n[lammps] {len(SEEDS)} runs each of {SAMPLE_STEPS} sampled steps after "
        f"{SOFT_STEPS} + {EQ_STEPS}: LAMMPS {wall['lammps']:.0f} s, engine {wall['engine']:.0f} s"
    )
    assert np.allclose(out["lammps"][0]["r"], out["engine"][0]["r"]), "different g(r) bins"
    return out


def _series(runs, code: str, key: str) -> tuple[float, float]:
    """Mean and standard error over the runs (the blocks are the independent runs)."""
    return block_mean_error(np.concatenate([r[key] for r in runs[code]]), len(SEEDS))


def _within_run_error(runs, code: str, key: str) -> float:
    """The standard error that 10 blocks inside each run would claim (for comparison)."""
    errs = [block_mean_error(r[key], 10)[1] for r in runs[code]]
    return float(np.sqrt(np.mean(np.square(errs))) / math.sqrt(len(SEEDS)))


@validation
@pytest.mark.parametrize("quantity", ["p", "temp"])
def test_thermo_matches_lammps(runs, quantity):
    (me, ee), (ml, el) = _series(runs, "engine", quantity), _series(runs, "lammps", quantity)
    sigma = math.hypot(ee, el)
    extra = ""
    if quantity == "p":
        mf, ef = _series(runs, "lammps", "p_full")
        diff = np.concatenate([r["p_full"] - r["p"] for r in runs["lammps"]])
        md, ed = block_mean_error(diff, len(SEEDS))
        extra = (
            f"; LAMMPS press (all pair forces in the virial) {mf:.4f} ± {ef:.4f}, "
            f"{md:+.4f} ± {ed:.4f} from the dissipative and random forces; "
            f"within-run errors would be {_within_run_error(runs, 'engine', 'p'):.4f} / "
            f"{_within_run_error(runs, 'lammps', 'p'):.4f}"
        )
    print(
        f"\n[lammps] {quantity}: engine {me:.5f} ± {ee:.5f}, LAMMPS {ml:.5f} ± {el:.5f}, "
        f"difference {(me - ml) / sigma:+.2f} sigma{extra}"
    )
    assert sigma > 0
    assert abs(me - ml) < 3.0 * sigma, (quantity, me, ee, ml, el)
    if quantity == "temp":
        # and both are the thermostat's temperature (T-06's tolerance)
        assert me == pytest.approx(0.1, rel=0.01) and ml == pytest.approx(0.1, rel=0.01)


def _g_stats(runs, code: str) -> tuple[np.ndarray, np.ndarray, int]:
    g, n = block_means(np.array([r["g"] for r in runs[code]]), len(SEEDS))
    return g.mean(axis=0), g.std(axis=0, ddof=1) / math.sqrt(n), n


@validation
def test_rdf_matches_lammps_bin_by_bin(runs):
    r = runs["engine"][0]["r"]
    ge, se, ne = _g_stats(runs, "engine")
    gl, sl, nl = _g_stats(runs, "lammps")
    var = se**2 + sl**2
    keep = (r >= R_RANGE[0]) & (r <= R_RANGE[1]) & (var > 0)
    t = (ge - gl)[keep] / np.sqrt(var[keep])
    # Welch–Satterthwaite degrees of freedom, bin by bin
    dof = var[keep] ** 2 / (se[keep] ** 4 / (ne - 1) + sl[keep] ** 4 / (nl - 1))
    pval = 2.0 * stats.t.sf(np.abs(t), dof)
    nbins = int(keep.sum())
    k = int(np.argmin(pval))
    dg = np.abs(ge - gl)[keep]
    j = int(np.argmax(dg))
    print(
        f"\n[lammps] g(r) over {nbins} bins in [{R_RANGE[0]}, {R_RANGE[1]}]: "
        f"max |Δg| {dg[j]:.4f} at r = {r[keep][j]:.3f} (t = {t[j]:+.2f}); "
        f"smallest p {pval[k]:.2e} at r = {r[keep][k]:.3f} (t = {t[k]:+.2f}, dof {dof[k]:.1f}), "
        f"bound {FAMILY_ALPHA / nbins:.2e}; |t| > 3 in {int((np.abs(t) > 3).sum())} bins, "
        f"mean t² {float(np.mean(t**2)):.2f}"
    )
    assert nbins > 100
    assert pval.min() > FAMILY_ALPHA / nbins, (r[keep][k], ge[keep][k], gl[keep][k], t[k])


def _peaks(r: np.ndarray, g: np.ndarray) -> dict[str, int]:
    """Bin of the first peak (the first local maximum above 1) and of the highest."""
    first = next(i for i in range(1, len(g) - 1) if g[i] > 1.0 and g[i] >= g[i + 1])
    return {"first": first, "highest": int(np.argmax(g))}


@validation
@pytest.mark.parametrize("peak", ["first", "highest"])
def test_rdf_peaks_match_lammps(runs, peak):
    r = runs["engine"][0]["r"]
    ge, se, _ = _g_stats(runs, "engine")
    gl, sl, _ = _g_stats(runs, "lammps")
    ie, il = _peaks(r, ge)[peak], _peaks(r, gl)[peak]
    sigma = math.hypot(se[il], sl[il])
    print(
        f"\n[lammps] {peak} peak of g(r): engine {ge[ie]:.4f} ± {se[ie]:.4f} at r = {r[ie]:.3f}, "
        f"LAMMPS {gl[il]:.4f} ± {sl[il]:.4f} at r = {r[il]:.3f}; at LAMMPS's r the engine has "
        f"{ge[il]:.4f}, difference {(ge[il] - gl[il]) / sigma:+.2f} sigma"
    )
    assert abs(ie - il) <= 1, (r[ie], r[il])
    assert abs(ge[il] - gl[il]) < 3.0 * sigma, (ge[il], se[il], gl[il], sl[il])
