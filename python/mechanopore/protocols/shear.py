"""T-27: the capsule in simple shear, against a Stokes-flow solution of the same capsule
(physics.md §5.6).

Runs (each an ordinary ``mechanopore run`` folder, resumable, under ``out``):

- ``poiseuille``: the channel without a capsule, walls at rest, body force ``poiseuille_force``:
  the fluid's local flow curve η(γ̇) (``analysis.rheology``), fitted by a power law over the
  shear rates of the shear runs;
- ``shear_U<u>``: the channel with its walls sliding at ∓U (``channel.wall_speeds``), the fluid
  started on the linear profile (``flow.initial_profile = "walls"``), the capsule in the middle.
  After ``develop`` the trajectory's frames give the bulk shear rate γ̇ (the mean profile in the
  columns away from the capsule, the middle half of the gap), the Taylor deformation
  D = (L − B)/(L + B) and the inclination θ of the capsule's long axis to the flow.

D and θ are taken from the time average of the deformation vector D (cos 2θ, sin 2θ), so that
thermal shape fluctuations, which have no preferred direction, average out instead of biasing D
upwards. Errors are standard errors over blocks of frames.

The reference (``analysis.stokes``) is the same capsule without noise in a Newtonian fluid at zero
Reynolds number, with η = η(γ̇) of the flow curve at the run's bulk rate, between walls placed
where the measured bulk profile reaches the wall speed (the slipping walls' effective position,
h = U/γ̇ from the middle), periodic images of the capsule at the box length. What the particle
fluid adds beyond that (inertia, shear thinning around the capsule, the discrete fluid at the
membrane) is what the comparison measures. The capillary number is Ca = η γ̇ R0 / K_s with
K_s = kBT ks / l0 the ring's stretching modulus (physics.md §5.3); Ca_R = η γ̇ / (k_n R0), with
k_n = kBT kR / (R0² l0) the radial springs' stiffness per unit length, is the one that sets the
shape's stiffness.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gsd.hoomd
import numpy as np

from mechanopore.analysis import rheology, stokes
from mechanopore.analysis.stats import block_means
from mechanopore.config import RunConfig, load_config, parse_config
from mechanopore.io.atomic import atomic_write_text
from mechanopore.simulation import Simulation


@dataclass(frozen=True)
class ShearSetup:
    """The box, capsule and run lengths of the shear protocol (DPD units; τ = 200 steps)."""

    length: float = 72.0
    height: float = 48.0
    diameter: float = 24.0
    beads: int = 80
    membrane: str = "impermeable"
    bending_constant: float = 0.0
    #: production steps before the measurement starts: 300 τ, four relaxation times of the
    #: shape at the lowest rate (the shape relaxes, the profile settles)
    develop: int = 60000
    #: production steps measured
    measure: int = 20000
    frame_every: int = 200
    soft_start_steps: int = 2000
    poiseuille_force: float = 0.02
    seed: int = 1
    threads: int = 1
    #: shear rates fitted by the flow curve's power law (around the shear runs' rates)
    rate_range: tuple[float, float] = (0.002, 0.08)


#: The paper-scale protocol's wall speeds (bulk rates of about 0.004 to 0.04).
DEFAULT_SPEEDS = (0.15, 0.3, 0.6, 1.2)
#: The paper-scale protocol of docs/physics.md's T-27 table (300 τ to relax, 100 τ measured).
FULL_SETUP = ShearSetup()
#: A minutes-long version: the quick study's capsule (Dc = 9.6, 32 beads) in a 36 × 24 box.
QUICK_SETUP = ShearSetup(
    length=36.0,
    height=24.0,
    diameter=9.6,
    beads=32,
    develop=6000,
    measure=6000,
    frame_every=100,
    soft_start_steps=500,
    poiseuille_force=0.04,
)
QUICK_SPEEDS = (0.3, 0.6)
#: The Stokes reference's wall discretisation for the quick version (1.0 at paper scale).
QUICK_STOKES = {"wall_spacing": 2.0}


def _base(setup: ShearSetup) -> dict[str, Any]:
    return {
        "channel": {"kind": "straight", "length": setup.length, "height": setup.height},
        "run": {
            "seed": setup.seed,
            "threads": setup.threads,
            "steps": setup.develop + setup.measure,
            "trajectory_every": setup.frame_every,
            "soft_start_steps": setup.soft_start_steps,
            "checkpoint_every": max(
                setup.frame_every, 5000 // setup.frame_every * setup.frame_every
            ),
        },
    }


def shear_config(setup: ShearSetup, wall_speed: float) -> RunConfig:
    """The capsule between walls sliding at −U (bottom) and +U (top)."""
    data = _base(setup)
    data["channel"]["wall_speeds"] = [-wall_speed, wall_speed]
    data["flow"] = {"body_force": 0.0, "initial_profile": "walls"}
    # the capsule stays where it is (the transit's stopping point does not apply)
    data["protocol"] = {"target_x": setup.length}
    data["capsule"] = {
        "enabled": True,
        "diameter": setup.diameter,
        "beads": setup.beads,
        "centres": [[setup.length / 2, setup.height / 2]],
        "membrane": setup.membrane,
        "bending_constant": setup.bending_constant,
    }
    return parse_config(data)


def fluid_config(setup: ShearSetup, wall_speed: float) -> RunConfig:
    """The same sheared channel without the capsule: the fluid's own shear rate, stress and
    slip at this wall speed."""
    data = _base(setup)
    data["channel"]["wall_speeds"] = [-wall_speed, wall_speed]
    data["flow"] = {"body_force": 0.0, "initial_profile": "walls"}
    return parse_config(data)


def poiseuille_config(setup: ShearSetup) -> RunConfig:
    """The same channel without a capsule, walls at rest, driven by ``poiseuille_force``."""
    data = _base(setup)
    data["flow"] = {"body_force": setup.poiseuille_force}
    return parse_config(data)


def capsule_rings(path: str | Path, first_step: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps, rings (F, Nc, 2)) of the one capsule of a trajectory, x unwrapped about its centre
    bead: the particles of GSD type ``capsule`` in identifier order, ring beads then centre."""
    steps, rings = [], []
    with gsd.hoomd.open(str(path), "r") as t:
        for fr in t:
            if fr.configuration.step < first_step:
                continue
            cap = fr.particles.types.index("capsule")
            lx = float(fr.configuration.box[0])
            sel = fr.particles.typeid == cap
            p = fr.particles.position[sel, :2].astype(np.float64)
            ring, centre = p[:-1], p[-1]
            ring[:, 0] = centre[0] + (ring[:, 0] - centre[0] + 0.5 * lx) % lx - 0.5 * lx
            steps.append(int(fr.configuration.step))
            rings.append(ring)
    if not rings:
        raise ValueError(f"{path}: no capsule frame at or after step {first_step}")
    return np.array(steps), np.array(rings)


@dataclass
class FluidShear:
    """The capsule-free sheared channel: bulk rate over the middle half of the gap, the walls'
    stress, and the viscosity and effective half-gap they imply."""

    wall_speed: float
    shear_rate: float
    shear_rate_err: float
    stress: float
    stress_err: float

    @property
    def viscosity(self) -> float:
        return self.stress / self.shear_rate

    @property
    def half_gap(self) -> float:
        return self.wall_speed / self.shear_rate


def measure_fluid(folder: str | Path, setup: ShearSetup) -> FluidShear:
    """γ̇ and σ of a finished capsule-free shear run (frames at or after ``setup.develop``)."""
    folder = Path(folder)
    cfg = load_config(folder / "config.toml")
    traj = folder / "trajectory.gsd"
    prof = rheology.trajectory_profile(traj, first_step=setup.develop)
    h = setup.height
    rate, rate_err, _ = rheology.linear_rate(prof, 0.25 * h, 0.75 * h)
    ws = rheology.wall_shear_stress(
        traj, cfg.engine_model(cfg.run.seed), first_step=setup.develop, reach=cfg.wall.r_cut
    )
    return FluidShear(float(cfg.channel.wall_speeds[1]), rate, rate_err, ws.stress, ws.stress_err)


@dataclass
class ShearMeasurement:
    """One shear run, measured (module docstring)."""

    wall_speed: float
    shear_rate: float
    shear_rate_err: float
    #: where the bulk profile reaches ±U, from the middle (the walls' effective half-gap)
    half_gap: float
    #: the walls' shear stress on the fluid (``rheology.wall_shear_stress``)
    stress: float
    stress_err: float
    deformation: float
    deformation_err: float
    inclination_deg: float
    inclination_err: float
    area_change: float
    frames: int
    wrong_side: int | None


def measure_shear(folder: str | Path, setup: ShearSetup) -> ShearMeasurement:
    """γ̇, D and θ of a finished shear run (frames at or after ``setup.develop``)."""
    folder = Path(folder)
    cfg = load_config(folder / "config.toml")
    u = float(cfg.channel.wall_speeds[1])
    traj = folder / "trajectory.gsd"
    prof = rheology.trajectory_profile(
        traj,
        first_step=setup.develop,
        exclude_x=(setup.length / 2, setup.diameter),
    )
    h = setup.height
    rate, rate_err, _ = rheology.linear_rate(prof, 0.25 * h, 0.75 * h)
    ws = rheology.wall_shear_stress(
        traj, cfg.engine_model(cfg.run.seed), first_step=setup.develop, reach=cfg.wall.r_cut
    )
    _, rings = capsule_rings(traj, setup.develop)
    dv, areas = [], []
    for ring in rings:
        d, ang = stokes.taylor_and_angle(ring)
        dv.append([d * math.cos(2 * math.radians(ang)), d * math.sin(2 * math.radians(ang))])
        areas.append(stokes._area(ring))
    dv = np.array(dv)
    mean = dv.mean(axis=0)
    blocks, nb = block_means(dv)
    d_blocks = np.hypot(blocks[:, 0], blocks[:, 1])
    a_blocks = 0.5 * np.degrees(np.arctan2(blocks[:, 1], blocks[:, 0]))

    def sem(v: np.ndarray) -> float:
        return float(v.std(ddof=1) / math.sqrt(nb)) if nb > 1 else float("nan")

    summary = (
        json.loads((folder / "summary.json").read_text())
        if (folder / "summary.json").exists()
        else {}
    )
    caps = summary.get("capsules") or [{}]
    a0 = math.pi * (setup.diameter / 2) ** 2
    return ShearMeasurement(
        wall_speed=u,
        shear_rate=rate,
        shear_rate_err=rate_err,
        half_gap=abs(u / rate) if rate else float("nan"),
        stress=ws.stress,
        stress_err=ws.stress_err,
        deformation=float(np.hypot(*mean)),
        deformation_err=sem(d_blocks),
        inclination_deg=float(0.5 * math.degrees(math.atan2(mean[1], mean[0]))),
        inclination_err=sem(a_blocks),
        area_change=float(np.mean(areas) / a0 - 1.0),
        frames=len(rings),
        wrong_side=caps[0].get("wrong_side"),
    )


@dataclass
class ShearRow:
    """One line of the T-27 table: the particle run beside the Stokes reference."""

    run: ShearMeasurement
    fluid: FluidShear
    #: η(γ̇) of the Poiseuille flow curve at the capsule-free rate (the cross-check of η)
    viscosity_flow_curve: float
    ca: float
    ca_radial: float
    reynolds: float
    stokes_deformation: float
    stokes_inclination_deg: float
    #: the Stokes reference's bulk rate in the columns the particle run measures
    stokes_far_rate: float
    ratio: float
    #: its standard error: D's, and σ's carried through the reference (D ∝ σ at small Ca)
    ratio_err: float
    #: the reference again with its walls' speed scaled so that its rate beside the capsule is
    #: the particle run's (the shear that reaches the capsule matched, not the wall speed)
    matched_deformation: float
    matched_inclination_deg: float
    matched_far_rate: float
    matched_ratio: float


@dataclass
class ShearResult:
    setup: ShearSetup
    flow_curve_k: float
    flow_curve_n: float
    rows: list[ShearRow] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        return {
            "setup": asdict(self.setup),
            "flow_curve": {
                "K": self.flow_curve_k,
                "n": self.flow_curve_n,
                "law": "eta = K rate^(n-1)",
            },
            "rows": [asdict(r) for r in self.rows],
        }

    def table(self) -> str:
        head = (
            "| U | fluid γ̇₀ | fluid σ₀ | η = σ₀/γ̇₀ | η flow curve | Ca | Ca_R | Re | "
            "D (particles) | D (Stokes) | ratio | θ (particles) | θ (Stokes) | "
            "γ̇ beside the capsule (particles / Stokes) | D, θ (Stokes, that γ̇ matched) | "
            "ratio (matched) | area | wrong side |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
        )
        lines = [head]
        for r in self.rows:
            m, f = r.run, r.fluid
            lines.append(
                f"| {m.wall_speed:g} | {f.shear_rate:.4f} ± {f.shear_rate_err:.4f} | "
                f"{f.stress:.3f} ± {f.stress_err:.3f} | {f.viscosity:.1f} | "
                f"{r.viscosity_flow_curve:.1f} | {r.ca:.4f} | {r.ca_radial:.3f} | "
                f"{r.reynolds:.2f} | "
                f"{m.deformation:.4f} ± {m.deformation_err:.4f} | {r.stokes_deformation:.4f} | "
                f"{r.ratio:.3f} ± {r.ratio_err:.3f} | "
                f"{m.inclination_deg:.1f} ± {m.inclination_err:.1f}° | "
                f"{r.stokes_inclination_deg:.1f}° | "
                f"{m.shear_rate:.4f} / {r.stokes_far_rate:.4f} | "
                f"{r.matched_deformation:.4f}, {r.matched_inclination_deg:.1f}° | "
                f"{r.matched_ratio:.3f} | "
                f"{100 * m.area_change:+.2f} % | {m.wrong_side} |"
            )
        return "\n".join(lines)


def run_folder(cfg: RunConfig, out: Path, progress: bool) -> None:
    """One run through the driver; a finished folder is kept as it is (resumable)."""
    summary = out / "summary.json"
    if summary.exists() and json.loads(summary.read_text()).get("status") == "complete":
        return
    res = Simulation(cfg, out, progress=progress, resume=True).run()
    if res.get("status") != "complete":
        raise (
            KeyboardInterrupt
            if res.get("status") == "interrupted"
            else RuntimeError(f"{out}: run {res.get('status')}: {res.get('error')}")
        )


def shear_protocol(
    out: str | Path,
    wall_speeds: list[float],
    setup: ShearSetup | None = None,
    *,
    progress: bool = True,
    stokes_options: dict[str, Any] | None = None,
) -> ShearResult:
    """Runs (or resumes) the Poiseuille and shear runs and writes ``shear.json`` and
    ``shear.md`` (the table) into ``out``."""
    setup = setup or ShearSetup()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    pcfg = poiseuille_config(setup)
    run_folder(pcfg, out / "poiseuille", progress)
    prof = rheology.trajectory_profile(
        out / "poiseuille" / "trajectory.gsd", first_step=setup.develop
    )
    curve = rheology.poiseuille_flow_curve(prof, setup.poiseuille_force, pcfg.system.mass)
    k, n = rheology.power_law(curve, *setup.rate_range)
    result = ShearResult(setup, k, n)
    opts = {"wall_spacing": 1.0} | (stokes_options or {})
    for u in wall_speeds:
        run_folder(fluid_config(setup, u), out / f"fluid_U{u:g}", progress)
        f = measure_fluid(out / f"fluid_U{u:g}", setup)
        cfg = shear_config(setup, u)
        folder = out / f"shear_U{u:g}"
        run_folder(cfg, folder, progress)
        m = measure_shear(folder, setup)
        model = stokes.RingModel.from_config(cfg)
        # the Newtonian fluid of the reference: the particle fluid's viscosity at this wall
        # speed, between walls where its capsule-free profile reaches ±U
        ref = stokes.steady_shear(
            model,
            f.shear_rate,
            f.viscosity,
            walls=f.half_gap,
            period=setup.length,
            far_columns=(setup.diameter, 0.25 * setup.height),
            **opts,
        )
        # the same reference with the shear that reaches the capsule matched
        scale = m.shear_rate / ref.far_rate
        matched = stokes.steady_shear(
            model,
            f.shear_rate * scale,
            f.viscosity,
            walls=f.half_gap,
            period=setup.length,
            far_columns=(setup.diameter, 0.25 * setup.height),
            **opts,
        )
        r0 = model.radius
        k_s = model.kbt * model.spring_constant / model.l0
        k_n = model.kbt * model.radial_constant / (r0**2 * model.l0)
        rho = cfg.system.density * cfg.system.mass
        ratio = m.deformation / ref.taylor_deformation
        result.rows.append(
            ShearRow(
                run=m,
                fluid=f,
                viscosity_flow_curve=rheology.viscosity_at(k, n, f.shear_rate),
                ca=f.stress * r0 / k_s,
                ca_radial=f.stress / (k_n * r0),
                reynolds=rho * f.shear_rate * r0**2 / f.viscosity,
                stokes_deformation=ref.taylor_deformation,
                stokes_inclination_deg=ref.inclination_deg,
                stokes_far_rate=ref.far_rate,
                ratio=ratio,
                ratio_err=ratio
                * math.hypot(m.deformation_err / m.deformation, f.stress_err / f.stress),
                matched_deformation=matched.taylor_deformation,
                matched_inclination_deg=matched.inclination_deg,
                matched_far_rate=matched.far_rate,
                matched_ratio=m.deformation / matched.taylor_deformation,
            )
        )
        atomic_write_text(out / "shear.json", json.dumps(result.to_json(), indent=2) + "\n")
        atomic_write_text(out / "shear.md", result.table() + "\n")
    return result
