"""The fluid's viscosity measured in its own flow (physics.md §8.2, T-24, T-27).

**Local viscosity from a Poiseuille profile.** In a steady flow driven by a body force f per
particle along x between walls at rest, x-averaged momentum balance is exact:
dσ_xy/dy = −m f n(y), so σ_xy(y) = −m f ∫_{y_c}^{y} n(y') dy' with y_c the plane where the mean
velocity has its maximum (σ_xy = 0 there). With the shear rate γ̇(y) = du/dy of the measured
profile, every height gives one point η(γ̇) = σ_xy / γ̇ of the flow curve. By symmetry y_c is the
middle of a channel between two flat walls. The fluid of this model is strongly
shear-thinning, so a single η only exists for a stated shear rate; ``power_law`` fits
η = K γ̇^(n−1) over a stated range and :func:`viscosity_at` evaluates it.

**Profiles from a trajectory.** :func:`trajectory_profile` bins the velocities of the frames of a
GSD trajectory (the steady part of a run) by height, optionally only in columns away from a
capsule.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import gsd.hoomd
import numpy as np


@dataclass
class Profile:
    """x-averaged steady profile: bin centres y, mean velocity u, number density n, and the
    standard error of u from the frame-to-frame scatter of block means."""

    y: np.ndarray
    u: np.ndarray
    n: np.ndarray
    u_err: np.ndarray
    frames: int


def trajectory_profile(
    path: str | os.PathLike,
    *,
    first_step: int,
    bin_width: float = 1.0,
    kind: int = 0,
    exclude_x: tuple[float, float] | None = None,
    blocks: int = 5,
) -> Profile:
    """Mean u_x(y) and n(y) of particles of ``kind`` over the frames at or after ``first_step``.

    ``exclude_x = (x_centre, half_width)`` leaves out the columns |x − x_centre| < half_width
    (periodic in x), e.g. around a capsule. Errors are the standard error over ``blocks``
    consecutive blocks of frames."""
    with gsd.hoomd.open(str(path), "r") as t:
        frames = [fr for fr in t if fr.configuration.step >= first_step]
    if not frames:
        raise ValueError(f"{path}: no frame at or after step {first_step}")
    lx, ly = float(frames[0].configuration.box[0]), float(frames[0].configuration.box[1])
    nb = max(1, int(round(ly / bin_width)))
    edges = np.linspace(0.0, ly, nb + 1)
    width_x = lx
    sums = np.zeros((len(frames), nb))
    counts = np.zeros((len(frames), nb))
    for k, fr in enumerate(frames):
        sel = fr.particles.typeid == kind
        x = fr.particles.position[sel, 0].astype(np.float64) + 0.5 * lx
        y = fr.particles.position[sel, 1].astype(np.float64) + 0.5 * ly
        vx = fr.particles.velocity[sel, 0].astype(np.float64)
        if exclude_x is not None:
            xc, half = exclude_x
            dx = (x - xc + 0.5 * lx) % lx - 0.5 * lx
            keep = np.abs(dx) >= half
            x, y, vx = x[keep], y[keep], vx[keep]
            width_x = lx - 2.0 * half
        idx = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, nb - 1)
        sums[k] = np.bincount(idx, weights=vx, minlength=nb)
        counts[k] = np.bincount(idx, minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = sums.sum(0) / counts.sum(0)
        nblk = max(1, min(blocks, len(frames)))
        parts = np.array_split(np.arange(len(frames)), nblk)
        bu = np.array([sums[p].sum(0) / counts[p].sum(0) for p in parts])
        err = bu.std(axis=0, ddof=1) / np.sqrt(nblk) if nblk > 1 else np.full(nb, np.nan)
    n = counts.mean(0) / (width_x * (ly / nb))
    return Profile(0.5 * (edges[1:] + edges[:-1]), u, n, err, len(frames))


def linear_rate(prof: Profile, y_lo: float, y_hi: float) -> tuple[float, float, float]:
    """(slope, its standard error, intercept) of a weighted straight-line fit u = a + γ̇ y over
    y_lo ≤ y ≤ y_hi."""
    sel = (prof.y >= y_lo) & (prof.y <= y_hi) & np.isfinite(prof.u)
    y, u = prof.y[sel], prof.u[sel]
    w = 1.0 / np.where(np.isfinite(prof.u_err[sel]) & (prof.u_err[sel] > 0), prof.u_err[sel], 1.0)
    coef, cov = np.polyfit(y, u, 1, w=w, cov="unscaled")
    # unscaled covariance with weights 1/σ is the statistical error; scale by the fit's χ²/dof
    # when the scatter exceeds the block errors
    resid = (u - np.polyval(coef, y)) * w
    dof = max(1, len(y) - 2)
    scale = max(1.0, float(np.sum(resid**2)) / dof)
    return float(coef[0]), float(np.sqrt(cov[0, 0] * scale)), float(coef[1])


@dataclass
class FlowCurve:
    """Points (γ̇, η) of the local flow curve and where they were taken (distance from the
    channel's middle)."""

    shear_rate: np.ndarray
    viscosity: np.ndarray
    y: np.ndarray


def poiseuille_flow_curve(
    prof: Profile,
    body_force: float,
    mass: float = 1.0,
    *,
    window: float = 3.0,
    wall_skip: float = 2.0,
) -> FlowCurve:
    """Local η(γ̇) of a body-force-driven profile between two flat walls at y = 0 and y = Ly
    (module docstring). The channel is symmetric, so y_c = Ly/2 and the two halves of the profile
    are averaged (folded) first. γ̇ at each distance from the middle is the slope of a cubic
    fitted to the folded u over ±``window``; the ``wall_skip`` rc next to the wall (layered,
    not a continuum) and the ``window`` around the middle are left out."""
    y, u, n = prof.y, prof.u, prof.n
    if not np.all(np.isfinite(u)):
        raise ValueError("the profile has empty bins: use wider bins or more frames")
    dy = float(np.diff(y).mean())
    ly = float(y[-1] + 0.5 * dy)
    # fold: bin k and bin nb-1-k are at the same distance from the middle
    uf = 0.5 * (u + u[::-1])
    nf = 0.5 * (n + n[::-1])
    half = len(y) // 2
    s = np.abs(y[half:] - 0.5 * ly)  # distance from the middle, upper half
    uh, nh = uf[half:], nf[half:]
    # |σ(s)| = m f ∫_0^s n ds' (the bins start at the middle when nb is even)
    edges = np.concatenate([[s[0] - 0.5 * dy], s + 0.5 * dy])
    cum = np.concatenate([[0.0], np.cumsum(nh * dy)])
    sigma = mass * abs(body_force) * np.interp(s, edges - edges[0], cum)
    rates, etas, ds = [], [], []
    for k, sk in enumerate(s):
        if sk < window or sk > 0.5 * ly - wall_skip:
            continue
        sel = np.abs(s - sk) <= window
        # a local cubic: its slope at sk errs by O(window⁴ u⁽⁵⁾), a straight line's by
        # O(window² u‴), which matters for a strongly shear-thinning (plug-like) profile
        deg = 3 if sel.sum() >= 5 else 1
        coef = np.polyfit(s[sel] - sk, uh[sel], deg)
        slope = -coef[-2]  # u falls away from the middle
        if slope <= 0:
            continue
        rates.append(slope)
        etas.append(sigma[k] / slope)
        ds.append(sk)
    return FlowCurve(np.array(rates), np.array(etas), np.array(ds))


def power_law(curve: FlowCurve, lo: float, hi: float) -> tuple[float, float]:
    """(K, n) of η = K γ̇^(n−1) fitted in log–log to the points with lo ≤ γ̇ ≤ hi."""
    sel = (curve.shear_rate >= lo) & (curve.shear_rate <= hi)
    if sel.sum() < 3:
        raise ValueError(
            f"only {int(sel.sum())} flow-curve points between shear rates {lo:g} and {hi:g}"
        )
    slope, icpt = np.polyfit(np.log(curve.shear_rate[sel]), np.log(curve.viscosity[sel]), 1)
    return float(np.exp(icpt)), float(slope + 1.0)


def viscosity_at(k: float, n: float, shear_rate: float) -> float:
    """η = K γ̇^(n−1)."""
    return float(k * shear_rate ** (n - 1.0))


@dataclass
class WallStress:
    """Mean shear stress the two flat walls exert on the fluid, σ = (F_top − F_bottom)/(2 L),
    with its standard error over blocks of frames."""

    stress: float
    stress_err: float
    top: float
    bottom: float
    frames: int


def wall_shear_stress(
    path: str | os.PathLike,
    model: dict,
    *,
    first_step: int,
    reach: float,
    blocks: int = 5,
) -> WallStress:
    """The walls' x-force on the fluid, from the frames of a trajectory at or after
    ``first_step``: the fluid particles within ``reach`` of a wall (``wall.r_cut``: the only
    ones a wall acts on) are put into an engine of ``model`` (the run's fluid model, walls
    included) and their forces summed without the random terms (zero mean). Their pair forces
    on one another cancel exactly (antisymmetry, T-01), so the sum is the walls' force. Between
    sliding walls this is the shear stress of the simple shear, measured in the run itself;
    the crossing rule's impulses are left out (below 10⁻⁶ per particle-step)."""
    from mechanopore.engine import make_engine

    # the random forces have zero mean but an amplitude ~ σ/√dt per pair and step: leaving them
    # out (σ = √(2 kBT γ) → 0 with kBT → 0; the engine takes kBT > 0, so 1e-30, which leaves a
    # random force ~1e-14 of its size) keeps the conservative and dissipative forces, whose mean
    # is the same, with a far smaller frame-to-frame scatter
    quiet = dict(model, kbt=1e-30)
    ly, lx = float(model["ly"]), float(model["lx"])
    tops, bottoms = [], []
    with gsd.hoomd.open(str(path), "r") as t:
        for fr in t:
            step = int(fr.configuration.step)
            if step < first_step:
                continue
            fluid = fr.particles.typeid == fr.particles.types.index("fluid")
            x = fr.particles.position[fluid, 0].astype(np.float64) + 0.5 * lx
            y = fr.particles.position[fluid, 1].astype(np.float64) + 0.5 * ly
            vx = fr.particles.velocity[fluid, 0].astype(np.float64)
            vy = fr.particles.velocity[fluid, 1].astype(np.float64)
            spin = np.asarray(fr.log["particles/spin"], dtype=np.float64)[fluid]
            sums = []
            for sel in (y > ly - reach, y < reach):
                n = int(sel.sum())
                part = {
                    "x": np.ascontiguousarray(np.mod(x[sel], lx)),
                    "y": np.ascontiguousarray(y[sel]),
                    "vx": np.ascontiguousarray(vx[sel]),
                    "vy": np.ascontiguousarray(vy[sel]),
                    "spin": np.ascontiguousarray(spin[sel]),
                    "id": np.arange(
                        n, dtype=np.uint32
                    ),  # dense ids; without noise they key nothing
                    "kind": np.zeros(n, dtype=np.uint8),
                }
                e = make_engine(quiet, part, step=step)
                fx, _, _ = e.evaluate_forces()
                sums.append(float(np.sum(fx)))
            tops.append(sums[0])
            bottoms.append(sums[1])
    if not tops:
        raise ValueError(f"{path}: no frame at or after step {first_step}")
    top, bottom = np.array(tops), np.array(bottoms)
    per_frame = (top - bottom) / (2.0 * lx)
    nb = max(1, min(blocks, len(per_frame)))
    bm = np.array([p.mean() for p in np.array_split(per_frame, nb)])
    err = float(bm.std(ddof=1) / np.sqrt(nb)) if nb > 1 else float("nan")
    return WallStress(
        float(per_frame.mean()), err, float(top.mean()), float(bottom.mean()), len(per_frame)
    )
