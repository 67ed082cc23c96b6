"""Run configuration: pydantic models, TOML load/dump, and the engine's model dict.

Every section is optional and defaults to the paper's values (Rajkamal & Vedantam 2021; see
``docs/physics.md`` §1.1 and the ambiguity register §7 for the [C] choices). Units are DPD units:
length rc, mass m, energy such that ``kbt = 0.1``.

A config file looks like::

    [system]              # kbt, density, mass, inertia
    [fluid]               # fluid–fluid FDPD pair: a, gamma_par, gamma_perp, r_cut
    [wall]                # IFP wall (physics.md §4): alpha, a, gamma_par, gamma_perp, r_cut,
                          #   lateral_weight
    [channel]             # kind = "straight" | "constriction" | "polylines" | "periodic"
    [[channel.walls]]     # only for kind = "polylines": points, fluid_side, closed
    [integrator]          # dt, lambda, noise, pair_precision, spin
    [flow]                # body_force, body_force_y
    [run]                 # steps, seed, threads, output cadences, soft start, sort_every, skin

Validation is strict: unknown keys are rejected, numbers must be numbers (TOML integers are
accepted for floats; floats are not accepted for integers), NaN and infinities are rejected, and
cross-field checks (channel geometry) run before anything is built. Every problem is reported in
one :class:`ConfigError`, one line each, as ``<dotted.field.path>: <message>``.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import tomllib
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
import tomli_w
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from mechanopore import geometry

__all__ = [
    "HASH_NEUTRAL",
    "ChannelConfig",
    "ConfigError",
    "FlowConfig",
    "FluidConfig",
    "IntegratorConfig",
    "RunConfig",
    "RunSettings",
    "SystemConfig",
    "WallConfig",
    "WallPolylineConfig",
    "dump_config",
    "hash_view",
    "load_config",
    "parse_config",
]

SEED_LIMIT = 2**32
#: Largest accepted time step; the paper uses 0.005 (physics.md §1.1).
DT_MAX = 0.05
#: Smallest accepted moment of inertia (physics.md §2.6).
INERTIA_MIN = 0.01


#: Memory per particle of a run, engine and Python outputs together, with margin (the engine
#: alone takes about 163 B, 184 B measured at 10^6 particles; bench/RESULTS.md).
BYTES_PER_PARTICLE = 400


def _physical_memory() -> int | None:
    """This machine's physical memory in bytes (None where it cannot be read)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        return None


class ConfigError(Exception):
    """A configuration could not be read or is invalid.

    ``str(error)`` lists every problem, one per line, as ``<dotted.field.path>: <message>``
    (for file-level problems the path is the file name).

    Attributes:
        problems: the ``(path, message)`` pairs.
        source: the file that was read, if any.
    """

    def __init__(self, problems: list[tuple[str, str]], source: str | os.PathLike | None = None):
        self.problems = list(problems)
        self.source = None if source is None else str(source)
        super().__init__("\n".join(f"{path}: {msg}" for path, msg in self.problems))

    def __str__(self) -> str:
        return "\n".join(f"{path}: {msg}" for path, msg in self.problems)

    def __reduce__(self) -> tuple[Any, ...]:  # picklable (e.g. across process pools)
        return (type(self), (self.problems, self.source))


class _Section(BaseModel):
    """Base of every config model: unknown keys rejected, strict scalar types, finite floats."""

    model_config = ConfigDict(
        extra="forbid",
        strict=True,
        allow_inf_nan=False,
        validate_by_name=True,
        validate_by_alias=True,
    )


def _as_list(value: Any) -> Any:
    """Accept tuples and numpy arrays where a TOML array (a list) is expected."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------


class SystemConfig(_Section):
    """``[system]``: thermodynamic state and particle properties (physics.md §1.1, §2.6).

    ``inertia`` is the moment of inertia of every particle (m rc²). The default 0.125 is a 2D
    disc of radius rc/2. The bulk spin relaxation rate is about 3.53/I (physics.md §8.4); below
    about 0.02 at dt = 0.005 the spin integration becomes unstable, so values below 0.01 are
    rejected.
    """

    model_config = _Section.model_config

    kbt: float = Field(0.1, gt=0, description="Temperature kBT (energy unit; paper 0.1).")
    density: float = Field(3.0, gt=0, description="Fluid number density per area (rc^-2).")
    mass: float = Field(
        1.0,
        gt=0,
        description="[C] particle mass m; the paper says all masses are equal but gives no value.",
    )
    inertia: float = Field(
        0.125,
        ge=INERTIA_MIN,
        description=(
            "[C] moment of inertia I = m R^2/2 with R = rc/2 (2D disc); paper gives none; "
            "< 0.02 is unstable at dt = 0.005."
        ),
    )


class FluidConfig(_Section):
    """``[fluid]``: the fluid–fluid FDPD pair (physics.md §2.2, §2.7).

    Weight Γ = 1 − r/r_cut; conservative amplitude ``a``; dissipative coefficients ``gamma_par``
    (along the line of centres) and ``gamma_perp`` (transverse); random amplitudes follow from
    σ² = 2 kBT γ.
    """

    model_config = _Section.model_config

    a: float = Field(50.0, ge=0, description="Conservative amplitude (paper 50).")
    gamma_par: float = Field(45.0, ge=0, description="Central dissipative coefficient (45).")
    gamma_perp: float = Field(45.0, ge=0, description="Transverse dissipative coefficient (45).")
    r_cut: float = Field(1.0, gt=0, description="Cutoff radius rc (length unit, 1).")


class WallConfig(_Section):
    """``[wall]``: the imaginary-fluid-particle (IFP) wall (physics.md §4.3).

    Each particle within ``r_cut`` of a wall polyline interacts with one imaginary particle at rest
    at its nearest wall point. Lateral friction γ⊥_fw = α Γ² γ⊥ with ``lateral_weight = "single"``
    (the paper's γ⊥_fw applied once; α = 1 gives no-slip); ``"double"`` is the literal reading with
    weight Γ⁴, kept for comparison (it needs an unstable α ≳ 8 for no-slip).
    """

    model_config = _Section.model_config

    alpha: float = Field(
        1.0,
        ge=0,
        description="[C] slip parameter alpha; paper gives no value; 1.0 gives no-slip (§4.6).",
    )
    a: float = Field(
        50.0,
        ge=0,
        description=(
            "[C] wall conservative amplitude; not given, 50 as for all pairs (crossing rare)."
        ),
    )
    gamma_par: float = Field(45.0, ge=0, description="Wall central dissipative coefficient (45).")
    gamma_perp: float = Field(
        45.0, ge=0, description="Wall transverse coefficient gamma_perp before alpha (45)."
    )
    r_cut: float = Field(1.0, gt=0, description="Wall interaction range (1).")
    lateral_weight: Literal["single", "double"] = Field(
        "single",
        description=(
            "[C] weight of the wall lateral friction: 'single' = alpha Gamma^2 gamma_perp once "
            "(no-slip at alpha = 1); 'double' = literal Gamma^4."
        ),
    )


class WallPolylineConfig(_Section):
    """One ``[[channel.walls]]`` entry: a wall polyline (see :mod:`mechanopore.geometry`).

    The fluid lies on ``fluid_side`` of the direction of travel; ``closed = true`` joins the last
    point back to the first (do not repeat the first point).
    """

    model_config = _Section.model_config

    points: list[list[float]] = Field(
        ..., min_length=2, description="Vertices [[x, y], ...] inside the box (rc)."
    )
    fluid_side: Literal["left", "right"] = Field(
        ..., description="Side of the direction of travel on which the fluid lies."
    )
    closed: bool = Field(False, description="Whether the last point joins back to the first.")
    velocity: list[float] = Field(
        default_factory=lambda: [0.0, 0.0],
        min_length=2,
        max_length=2,
        description="[vx, vy] of the wall, which slides along itself (every segment parallel "
        "to it); its imaginary particles move with it. [0, 0]: at rest.",
    )

    @field_validator("points", mode="before")
    @classmethod
    def _points_as_lists(cls, value: Any) -> Any:
        value = _as_list(value)
        if isinstance(value, list):
            return [_as_list(p) for p in value]
        return value

    @model_validator(mode="after")
    def _slides_along_itself(self) -> WallPolylineConfig:
        vx, vy = self.velocity
        speed = float(np.hypot(vx, vy))
        if speed == 0.0 or any(len(p) != 2 for p in self.points):
            return self
        pts = np.asarray(self.points, dtype=np.float64)
        seg = (np.roll(pts, -1, axis=0) - pts) if self.closed else np.diff(pts, axis=0)
        across = np.abs(vx * seg[:, 1] - vy * seg[:, 0])
        if np.any(across > 1e-9 * speed * np.hypot(seg[:, 0], seg[:, 1])):
            raise ValueError(
                "velocity: a moving wall must slide along itself (every segment parallel to "
                "its velocity), so that its shape does not move"
            )
        return self

    @field_validator("points")
    @classmethod
    def _points_are_pairs(cls, value: list[list[float]]) -> list[list[float]]:
        bad = [k for k, p in enumerate(value) if len(p) != 2]
        if bad:
            raise ValueError(
                f"every point must be [x, y]; point(s) {', '.join(map(str, bad[:5]))} "
                f"have {len(value[bad[0]])} coordinate(s)"
            )
        return value


ChannelKind = Literal["straight", "constriction", "polylines", "periodic"]


class ChannelConfig(_Section):
    """``[channel]``: the box and its walls (physics.md §1.2).

    The box is ``[0, length] x [0, height]``, periodic in x. Kinds:

    * ``"straight"``: flat walls at y = 0 and y = height;
    * ``"constriction"``: converging–diverging walls; regions inlet / converging / constriction /
      diverging / outlet along x (their lengths must sum to ``length``), symmetric about
      y = height/2, gap ``constriction_width`` in the constriction;
    * ``"polylines"``: arbitrary walls in ``walls`` (at least one);
    * ``"periodic"``: no walls, periodic in y too (bulk tests).

    The constriction fields are kept (and written back) for every kind but only used by
    ``"constriction"``.
    """

    model_config = _Section.model_config

    kind: ChannelKind = Field("straight", description="Channel geometry kind.")
    length: float = Field(300.0, gt=0, description="Box length Lx = x period (rc).")
    height: float = Field(40.0, gt=0, description="Box height Ly (rc).")
    inlet_length: float = Field(70.0, ge=0, description="Constriction: flat inlet length.")
    converging_length: float = Field(70.0, ge=0, description="Constriction: converging length.")
    constriction_length: float = Field(20.0, ge=0, description="Constriction: narrow part length.")
    diverging_length: float = Field(70.0, ge=0, description="Constriction: diverging length.")
    outlet_length: float = Field(70.0, ge=0, description="Constriction: flat outlet length.")
    constriction_width: float = Field(
        12.0,
        gt=0,
        validate_default=True,
        description="Constriction: gap W between the walls (paper 12; also 8, 16).",
    )
    walls: list[WallPolylineConfig] = Field(
        default_factory=list,
        validate_default=True,
        description="Wall polylines for kind = 'polylines'.",
    )
    wall_speeds: list[float] = Field(
        default_factory=lambda: [0.0, 0.0],
        min_length=2,
        max_length=2,
        description="Straight channel: x-velocities [bottom, top] of its walls, which slide "
        "along themselves (simple shear with [-U, U]); [0, 0]: at rest.",
    )

    @field_validator("walls", mode="before")
    @classmethod
    def _walls_as_list(cls, value: Any) -> Any:
        return _as_list(value)

    @field_validator("constriction_width")
    @classmethod
    def _width_below_height(cls, value: float, info: ValidationInfo) -> float:
        height = info.data.get("height")
        if info.data.get("kind") == "constriction" and height is not None and value >= height:
            raise ValueError(
                f"must satisfy 0 < constriction_width < height = {height:g} (got {value:g})"
            )
        return value

    @field_validator("walls")
    @classmethod
    def _walls_consistent(
        cls, value: list[WallPolylineConfig], info: ValidationInfo
    ) -> list[WallPolylineConfig]:
        kind = info.data.get("kind")
        if kind is None:
            return value
        if kind != "polylines":
            if value:
                raise ValueError(f"walls are only used with kind = 'polylines' (kind is {kind!r})")
            return value
        if not value:
            raise ValueError(
                "kind = 'polylines' needs at least one wall: add [[channel.walls]] with "
                "points = [[x, y], ...] and fluid_side = 'left' or 'right'"
            )
        length, height = info.data.get("length"), info.data.get("height")
        if length is None or height is None:
            return value
        polylines = [
            geometry.Polyline(np.asarray(w.points, dtype=np.float64), w.fluid_side, w.closed)
            for w in value
        ]
        geometry.validate_polylines(polylines, length, height)
        return value

    @model_validator(mode="after")
    def _only_flat_walls_slide(self) -> ChannelConfig:
        if any(v != 0.0 for v in self.wall_speeds) and self.kind != "straight":
            raise ValueError(
                f"wall_speeds: only the flat walls of kind = 'straight' slide (kind is "
                f"{self.kind!r}; polylines take a velocity per [[channel.walls]] entry)"
            )
        return self

    @model_validator(mode="after")
    def _lengths_sum(self) -> ChannelConfig:
        if self.kind == "constriction":
            parts = (
                self.inlet_length,
                self.converging_length,
                self.constriction_length,
                self.diverging_length,
                self.outlet_length,
            )
            total = sum(parts)
            if abs(total - self.length) > 1e-9 * max(1.0, abs(self.length)):
                raise ValueError(
                    "for kind = 'constriction' the region lengths must sum to length: "
                    "inlet_length + converging_length + constriction_length + diverging_length "
                    f"+ outlet_length = {' + '.join(f'{p:g}' for p in parts)} = {total:g}, "
                    f"but length = {self.length:g}"
                )
        return self

    def to_geometry(self) -> geometry.Channel:
        """The box and its wall polylines (:class:`mechanopore.geometry.Channel`), built from
        ``kind``: what the geometry functions take (they never read a configuration)."""
        length, height = float(self.length), float(self.height)
        if self.kind == "straight":
            walls, inlet_end = geometry.straight_channel(length, height), length
        elif self.kind == "constriction":
            walls = geometry.constriction_channel(
                length,
                height,
                self.inlet_length,
                self.converging_length,
                self.constriction_length,
                self.diverging_length,
                self.outlet_length,
                self.constriction_width,
            )
            inlet_end = float(self.inlet_length)
        elif self.kind == "polylines":
            walls = [
                geometry.Polyline(np.asarray(w.points, dtype=np.float64), w.fluid_side, w.closed)
                for w in self.walls
            ]
            inlet_end = None
        else:  # periodic: no walls
            walls, inlet_end = [], None
        return geometry.Channel(length, height, tuple(walls), inlet_end)


class IntegratorConfig(_Section):
    """``[integrator]``: modified velocity-Verlet (Groot & Warren 1997; physics.md §3).

    ``lambda`` (TOML key; ``lambda_`` in Python) is the predictor parameter of MVV. ``spin = false``
    freezes all spins at zero (standard DPD).
    """

    model_config = _Section.model_config

    dt: float = Field(0.005, gt=0, le=DT_MAX, description="Time step (paper 0.005; <= 0.05).")
    lambda_: float = Field(
        0.5,
        ge=0,
        le=1,
        alias="lambda",
        description="[C] MVV predictor lambda; 0.5 keeps kBT exact, 0.65 cools by 3-6 % here (§3).",
    )
    noise: Literal["uniform", "gaussian"] = Field(
        "uniform",
        description=(
            "[C] distribution of the unit-variance random numbers; both give the same FDT "
            "(uniform is cheaper)."
        ),
    )
    pair_precision: Literal["double", "mixed"] = Field(
        "mixed",
        description=(
            "[C] arithmetic of the particle-pair kernel: 'mixed' (f32 kernel, forces summed and "
            "particles integrated in f64) or 'double' (f64); physics.md §3.1. Both are bitwise "
            "reproducible; mixed is the default since the long validation passes with it "
            "(docs/decisions.md)."
        ),
    )
    spin: bool = Field(True, description="Integrate particle spins (False = standard DPD).")


class FlowConfig(_Section):
    """``[flow]``: body force per particle driving the flow (physics.md §1.1; paper f = 0.06)."""

    model_config = _Section.model_config

    body_force: float = Field(0.06, description="Body force per particle along +x.")
    body_force_y: float = Field(0.0, description="Body force per particle along +y.")
    initial_profile: Literal["rest", "walls"] = Field(
        "rest",
        description="Mean velocity the fluid starts with: 'rest', or 'walls' = the linear "
        "profile between channel.wall_speeds (a sheared straight channel starts near its steady "
        "state instead of waiting for the walls' momentum to diffuse across).",
    )


class RunSettings(_Section):
    """``[run]``: length, seed, threads and output cadences (all in steps unless stated).

    ``seed = None`` means the caller must supply one (the CLI may pick and record it).
    ``trajectory_every = 0`` writes no trajectory. During the first ``soft_start_steps`` steps
    the time step is ``soft_start_dt_factor * dt``.
    """

    model_config = _Section.model_config

    steps: int = Field(20000, ge=0, description="Number of steps to run.")
    seed: int | None = Field(
        None, ge=0, lt=SEED_LIMIT, description="Random seed, 0 <= seed < 2**32."
    )
    threads: int = Field(1, ge=1, description="Worker threads of this simulation.")
    thermo_every: int = Field(100, ge=1, description="Thermodynamic log interval.")
    trajectory_every: int = Field(1000, ge=0, description="Trajectory frame interval (0 = none).")
    checkpoint_every: int = Field(10000, ge=1, description="Checkpoint interval.")
    fields_every: int = Field(10, ge=1, description="Field-binning (profiles) sampling interval.")
    field_bin: float = Field(1.0, gt=0, description="Field bin edge (rc).")
    soft_start_steps: int = Field(2000, ge=0, description="Steps run with the reduced time step.")
    soft_start_dt_factor: float = Field(
        0.1, gt=0, le=1, description="Time-step factor during the soft start (0 < f <= 1)."
    )
    sort_every: int = Field(
        50,
        ge=1,
        description="Longest interval between two rebuilds of the neighbour list, which sort the "
        "particles by cell (the list is also rebuilt when a particle moved more than skin/2, "
        "measured from the middle of all the displacements).",
    )
    skin: float = Field(
        0.3,
        gt=0,
        description="Verlet skin of the neighbour list (rc): pairs within the cutoff + skin are "
        "listed, and the list is rebuilt when a particle moved more than skin/2 from the middle of "
        "all the displacements (so a flow that carries the whole fluid does not). Speed only: the "
        "forces do not depend on it.",
    )


class CapsuleConfig(_Section):
    """``[capsule]``: the capsule model of physics.md §5 (a ring of ``beads`` beads plus a centre
    bead; ring springs, radial springs, an area term). Constants are dimensionless: the energies
    carry kBT (paper eqs. 10–11). Capsule–capsule pairs use ``r_cut = 1.5`` and the DPD constants
    below; fluid–capsule pairs use the ``[fluid]`` constants."""

    enabled: bool = Field(False, description="Add capsules (transit runs and studies).")
    centres: list[list[float]] = Field(
        default_factory=lambda: [[35.0, 20.0]],
        description="[C] start centre of each capsule (paper: not given; middle of the inlet).",
    )
    diameter: float = Field(24.0, gt=0, description="Capsule diameter Dc (24 rc = 12 µm, HeLa).")
    beads: int = Field(80, ge=8, le=2000, description="Membrane beads Nc (paper 80).")
    spring_constant: float = Field(800.0, ge=0, description="ks (paper 800).")
    radial_constant: float = Field(1600.0, ge=0, description="kR (paper 1600).")
    area_constant: float = Field(6000.0, ge=0, description="kA (paper 6000).")
    area_terms: float = Field(
        1.0,
        ge=0,
        description="[C] n_A, times the area term is counted (1 = one global term; eq. 11 "
        "literally sums Nc identical terms = 80).",
    )
    bonded_conservative: bool = Field(
        False,
        description="[C] bonded neighbours keep the capsule-capsule repulsion (literal reading; "
        "crumples the rest shape, physics.md §5.4).",
    )
    spring_rest: float | None = Field(
        None, gt=0, description="[C] l0; None = inscribed polygon side 2 R0 sin(pi/Nc)."
    )
    area_ref: float | None = Field(None, gt=0, description="A0; None = pi R0^2 (paper).")
    membrane: Literal["permeable", "impermeable"] = Field(
        "permeable",
        description="[C] 'permeable' (paper: fluid passes between the beads) or 'impermeable' "
        "(bounce-back on the segments between adjacent beads; physics.md §5.5).",
    )
    bending_constant: float = Field(
        0.0,
        ge=0,
        description="k_b: E_b = kBT k_b sum(1 - cos(theta - 2 pi/Nc)) over the ring's angles "
        "(paper: none, 0).",
    )
    inner_gamma: float | None = Field(
        None,
        ge=0,
        description="gamma_par = gamma_perp between two interior fluid particles (kind 'inner'); "
        "None = the [fluid] values (no viscosity contrast).",
    )
    interior: Literal["density", "kept"] = Field(
        "density",
        description="[C] interior fluid at insertion: 'density' = round(rho_local A_ring) "
        "particles, rho_local the fluid's density at the capsule (rest area A0), 'kept' = those "
        "that happen to lie inside (earlier protocol).",
    )
    r_cut: float = Field(1.5, gt=0, description="Capsule-capsule cutoff (paper 1.5).")
    a: float = Field(50.0, ge=0, description="Capsule-capsule conservative amplitude (50).")
    gamma_par: float = Field(45.0, ge=0, description="Capsule-capsule gamma_par (45).")
    gamma_perp: float = Field(45.0, ge=0, description="Capsule-capsule gamma_perp (45).")

    @field_validator("centres", mode="before")
    @classmethod
    def _centres_as_lists(cls, value: Any) -> Any:
        return _as_list(value)

    @field_validator("centres")
    @classmethod
    def _centres_are_pairs(cls, value: list[list[float]]) -> list[list[float]]:
        if not value:
            raise ValueError("give at least one centre [x, y]")
        for c in value:
            if len(c) != 2:
                raise ValueError(f"each centre is [x, y], got {c}")
        return value

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    def rest_length(self) -> float:
        """Spring rest length l0."""
        if self.spring_rest is not None:
            return self.spring_rest
        return 2.0 * self.radius * float(np.sin(np.pi / self.beads))

    def reference_area(self) -> float:
        """A0."""
        return self.area_ref if self.area_ref is not None else float(np.pi * self.radius**2)


class ProtocolConfig(_Section):
    """``[protocol]``: the transit protocol of physics.md §6.1 (all counts in steps)."""

    quiescent_box: float = Field(
        40.0,
        gt=0,
        description="[C] side of the periodic box of the quiescent reference (capsule at rest "
        "in fluid; away from walls, so it holds for every channel).",
    )
    quiescent_equilibrate: int = Field(10000, ge=0, description="Rest equilibration (50 tau).")
    quiescent_average: int = Field(20000, ge=1, description="Averaging of l0_q (100 tau).")
    sample_every: int = Field(20, ge=1, description="Capsule sampling interval (0.1 tau).")
    develop_window: int = Field(
        20000,
        ge=1,
        description="Flow-development window; steady when the flux changes less "
        "than develop_tolerance between two windows (100 tau).",
    )
    develop_tolerance: float = Field(0.02, gt=0, description="Relative flux change (2 %).")
    develop_min_windows: int = Field(2, ge=1, description="Fewest development windows.")
    develop_max_windows: int = Field(20, ge=1, description="Most development windows.")
    develop_tiles: int = Field(
        1,
        ge=1,
        le=64,
        description="[C] develop a straight channel's flow in one periodic segment of length "
        "length/develop_tiles, then tile it develop_tiles times along x and confirm it in the "
        "whole channel for one window or more (the flow of a straight channel does not depend "
        "on x; 1 = develop the whole channel).",
    )
    develop_confirm_window: int | None = Field(
        None,
        ge=100,
        description="[C] steps of each whole-channel window that confirms a tiled development "
        "(develop_tiles > 1), judged against the segment's last window by develop_tolerance, the "
        "fields binned in the last; None = develop_window (the segment has already met the "
        "criterion, so the confirmation checks the tiled state and decorrelates the copies).",
    )
    develop_seed: int = Field(
        12345,
        ge=0,
        lt=SEED_LIMIT,
        description="Seed of the shared developed flow (reused across run seeds and capsules).",
    )
    target_x: float = Field(
        265.0, gt=0, description="Stop when the capsule centroid reaches this x (outlet middle)."
    )
    max_transit_steps: int = Field(600000, ge=1, description="Safety limit of the transit.")

    @property
    def confirming_window(self) -> int:
        """The steps of a confirming window: ``develop_confirm_window``, or ``develop_window``
        where it is not set."""
        c = self.develop_confirm_window
        return self.develop_window if c is None else c


class RunConfig(_Section):
    """A complete run: every section optional, defaults are the paper's values."""

    model_config = _Section.model_config

    system: SystemConfig = Field(default_factory=SystemConfig)
    fluid: FluidConfig = Field(default_factory=FluidConfig)
    wall: WallConfig = Field(default_factory=WallConfig)
    channel: ChannelConfig = Field(default_factory=ChannelConfig)
    integrator: IntegratorConfig = Field(default_factory=IntegratorConfig)
    flow: FlowConfig = Field(default_factory=FlowConfig)
    run: RunSettings = Field(default_factory=RunSettings)
    capsule: CapsuleConfig = Field(default_factory=CapsuleConfig)
    protocol: ProtocolConfig = Field(default_factory=ProtocolConfig)

    @model_validator(mode="after")
    def _box_and_particles(self) -> RunConfig:
        """What the engine would refuse, said in the configuration's own fields: a box shorter
        than three cell widths, no particle at all, or more particles than the memory holds."""
        cut = max(self.fluid.r_cut, self.wall.r_cut)
        ch = self.channel
        if ch.length < 3.0 * cut:
            raise ValueError(
                f"channel.length: {ch.length:g} is below 3 cutoffs ({3.0 * cut:g}), the "
                "shortest box the neighbour grid allows"
            )
        if ch.kind == "periodic" and ch.height < 3.0 * cut:
            raise ValueError(
                f"channel.height: {ch.height:g} is below 3 cutoffs ({3.0 * cut:g}), the "
                "shortest periodic box the neighbour grid allows"
            )
        n = self.system.density * geometry.fluid_area(ch.to_geometry())
        if n < 1.0:
            raise ValueError(
                f"system.density: {self.system.density:g} per rc^2 gives no particle in the "
                f"fluid area ({geometry.fluid_area(ch.to_geometry()):g} rc^2; N = {n:.3g})"
            )
        need = n * BYTES_PER_PARTICLE
        have = _physical_memory()
        if have and need > 0.8 * have:
            raise ValueError(
                f"system.density: {self.system.density:g} per rc^2 makes N = {n:.3g} particles, "
                f"which need about {need / 2**30:.3g} GiB; this machine has {have / 2**30:.3g} GiB"
            )
        return self

    @model_validator(mode="after")
    def _tiles_need_a_straight_channel(self) -> RunConfig:
        k, ch = self.protocol.develop_tiles, self.channel
        if k == 1:
            if self.protocol.develop_confirm_window is not None:
                raise ValueError(
                    "protocol.develop_confirm_window: only a tiled development (develop_tiles "
                    "> 1) has a confirming window; remove it, or set develop_tiles"
                )
            return self
        if ch.kind != "straight":
            raise ValueError(
                f"protocol.develop_tiles: {k} tiles need a channel whose flow does not depend on "
                f"x (kind = 'straight'; kind is {ch.kind!r}): use 1"
            )
        # a segment no shorter than the channel is high (the periodic segment must not cut the
        # flow's own length scale) and than the neighbour grid's three cutoffs
        shortest = max(ch.height, 3.0 * max(self.fluid.r_cut, self.wall.r_cut))
        if ch.length / k < shortest:
            raise ValueError(
                f"protocol.develop_tiles: a segment of {ch.length / k:g} rc is shorter than "
                f"{shortest:g} rc (the channel's height, and three cutoffs); use at most "
                f"{int(ch.length // shortest)}"
            )
        return self

    @model_validator(mode="after")
    def _initial_profile_needs_flat_walls(self) -> RunConfig:
        if self.flow.initial_profile == "walls" and self.channel.kind != "straight":
            raise ValueError(
                "flow.initial_profile: 'walls' starts the linear profile between the flat "
                f"walls of kind = 'straight' (kind is {self.channel.kind!r})"
            )
        return self

    @model_validator(mode="after")
    def _capsule_fits(self) -> RunConfig:
        if not self.capsule.enabled:
            return self
        problem = geometry.check_fits(self.channel.to_geometry(), self.capsule.diameter)
        if problem:
            raise ValueError(f"capsule.diameter: {problem}")
        for c in self.capsule.centres:
            inside = geometry.in_fluid(
                np.array([c], dtype=float),
                self.channel.to_geometry().walls,
                self.channel.length,
            )
            if (
                not (0 <= c[0] < self.channel.length and 0 <= c[1] <= self.channel.height)
                or not (inside[0])
            ):
                raise ValueError(f"capsule.centres: centre {c} is not in the fluid region")
        ch, r = self.channel, self.capsule.radius
        # every capsule computation unwraps about the centre bead by minimum image: the ring
        # and one step's reach (1.5 rc) must stay within half the box
        if ch.length < 2.0 * r + 3.0:
            raise ValueError(
                f"channel.length: {ch.length:g} is too short for a capsule of diameter "
                f"{2 * r:g} (at least the diameter + 3 rc)"
            )
        if ch.kind == "periodic":
            if ch.height < 2.0 * r + 3.0:
                raise ValueError(
                    f"channel.height: {ch.height:g} is too short for a capsule of diameter "
                    f"{2 * r:g} (at least the diameter + 3 rc)"
                )
            for c in self.capsule.centres:
                if not r + 1.0 <= c[1] <= ch.height - r - 1.0:
                    raise ValueError(
                        f"capsule.centres: centre {c} puts the ring across the periodic seam "
                        f"y = 0 (keep {r + 1:g} <= y <= {ch.height - r - 1:g})"
                    )
        cs = self.capsule.centres
        for i in range(len(cs)):
            for j in range(i + 1, len(cs)):
                dx = (cs[i][0] - cs[j][0] + 0.5 * ch.length) % ch.length - 0.5 * ch.length
                dy = cs[i][1] - cs[j][1]
                if ch.kind == "periodic":
                    dy = (dy + 0.5 * ch.height) % ch.height - 0.5 * ch.height
                if np.hypot(dx, dy) < 2.0 * r + 1.0:
                    raise ValueError(
                        f"capsule.centres: capsules {i} and {j} overlap (centres {cs[i]} and "
                        f"{cs[j]}, closer than the diameter + 1 rc)"
                    )
        if self.protocol.target_x >= self.channel.length + self.capsule.centres[0][0]:
            raise ValueError("protocol.target_x: beyond one pass of the channel")
        return self

    def capsule_model(self, centre_id: int, bead_ids: list[int]) -> dict[str, Any]:
        """The engine dict of one capsule with these particle identifiers."""
        c = self.capsule
        return {
            "centre_id": int(centre_id),
            "bead_ids": [int(i) for i in bead_ids],
            "spring_rest": float(c.rest_length()),
            "radial_rest": float(c.radius),
            "spring_constant": float(c.spring_constant),
            "radial_constant": float(c.radial_constant),
            "area_constant": float(c.area_constant),
            "area_terms": float(c.area_terms),
            "area_ref": float(c.reference_area()),
            "bonded_conservative": bool(c.bonded_conservative),
            "bending_constant": float(c.bending_constant),
            "membrane": str(c.membrane),
        }

    def engine_model_with_capsules(
        self, seed: int, capsules: list[tuple[int, list[int]]]
    ) -> dict[str, Any]:
        """``engine_model`` plus the capsule kind, its pairs and the given capsules
        ((centre id, bead ids) each): fluid–capsule pairs take the ``[fluid]`` constants at the
        fluid cutoff, capsule–capsule pairs the ``[capsule]`` ones (physics.md §2.7)."""
        m = self.engine_model(seed)
        c = self.capsule
        m["kinds"] = ["fluid", "capsule"]
        m["pairs"].append(dict(m["pairs"][0], kind_b="capsule"))
        m["pairs"].append(
            {
                "kind_a": "capsule",
                "kind_b": "capsule",
                "a": float(c.a),
                "gamma_par": float(c.gamma_par),
                "gamma_perp": float(c.gamma_perp),
                "r_cut": float(c.r_cut),
            }
        )
        if c.inner_gamma is not None:
            # interior fluid: the fluid's constants with each solvent and the capsule, its own
            # dissipation with itself (noise amplitudes follow by fluctuation-dissipation)
            m["kinds"].append("inner")
            fluid_pair = m["pairs"][0]
            m["pairs"] += [
                dict(fluid_pair, kind_b="inner"),
                dict(fluid_pair, kind_a="capsule", kind_b="inner"),
                dict(
                    fluid_pair,
                    kind_a="inner",
                    kind_b="inner",
                    gamma_par=float(c.inner_gamma),
                    gamma_perp=float(c.inner_gamma) if fluid_pair["gamma_perp"] > 0 else 0.0,
                ),
            ]
        m["capsules"] = [self.capsule_model(cid, bids) for cid, bids in capsules]
        return m

    def with_overrides(
        self, steps: int | None = None, seed: int | None = None, threads: int | None = None
    ) -> RunConfig:
        """A validated copy with ``run.steps``, ``run.seed`` and/or ``run.threads`` replaced.

        ``None`` keeps the current value. Raises :class:`ConfigError` for invalid values.
        """
        data = self.model_dump(by_alias=True)
        for key, value in (("steps", steps), ("seed", seed), ("threads", threads)):
            if value is not None:
                data["run"][key] = value
        return parse_config(data)

    def _wall_velocities(self) -> list[list[float]]:
        """The velocity of each wall polyline, in ``ChannelConfig.to_geometry()`` order."""
        ch = self.channel
        if ch.kind == "straight":
            return [[ch.wall_speeds[0], 0.0], [ch.wall_speeds[1], 0.0]]
        if ch.kind == "polylines":
            return [list(w.velocity) for w in ch.walls]
        return [[0.0, 0.0] for _ in ch.to_geometry().walls]

    def engine_model(self, seed: int) -> dict[str, Any]:
        """The plain dict the Rust engine deserialises (it rejects unknown keys).

        Shape (floats as Python floats)::

            {"lx", "ly", "periodic_y", "kbt", "dt", "lambda", "mass", "inertia", "noise",
             "pair_precision", "spin", "seed", "body_force": [fx, fy], "kinds": ["fluid"],
             "pairs": [{"kind_a", "kind_b", "a", "gamma_par", "gamma_perp", "r_cut"}],
             "wall": {"a", "gamma_par", "gamma_perp", "alpha", "r_cut", "lateral_weight"},
             "polylines": [{"points", "fluid_side", "closed"}, ...], "sort_every", "skin"}

        Args:
            seed: the seed to run with (``run.seed`` is not used here), 0 <= seed < 2**32.
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
            raise TypeError(f"seed must be an integer, got {type(seed).__name__}")
        seed = int(seed)
        if not 0 <= seed < SEED_LIMIT:
            raise ValueError(f"seed must satisfy 0 <= seed < 2**32, got {seed}")
        ch, fl, wl = self.channel, self.fluid, self.wall
        return {
            "lx": float(ch.length),
            "ly": float(ch.height),
            "periodic_y": ch.kind == "periodic",
            "kbt": float(self.system.kbt),
            "dt": float(self.integrator.dt),
            "lambda": float(self.integrator.lambda_),
            "mass": float(self.system.mass),
            "inertia": float(self.system.inertia),
            "noise": str(self.integrator.noise),
            "pair_precision": str(self.integrator.pair_precision),
            "spin": bool(self.integrator.spin),
            "seed": seed,
            "body_force": [float(self.flow.body_force), float(self.flow.body_force_y)],
            "kinds": ["fluid"],
            "pairs": [
                {
                    "kind_a": "fluid",
                    "kind_b": "fluid",
                    "a": float(fl.a),
                    "gamma_par": float(fl.gamma_par),
                    "gamma_perp": float(fl.gamma_perp),
                    "r_cut": float(fl.r_cut),
                }
            ],
            "wall": {
                "a": float(wl.a),
                "gamma_par": float(wl.gamma_par),
                "gamma_perp": float(wl.gamma_perp),
                "alpha": float(wl.alpha),
                "r_cut": float(wl.r_cut),
                "lateral_weight": str(wl.lateral_weight),
            },
            "polylines": [
                dict(pl.to_dict(), velocity=[float(v[0]), float(v[1])])
                for pl, v in zip(ch.to_geometry().walls, self._wall_velocities(), strict=True)
            ],
            "sort_every": int(self.run.sort_every),
            "skin": float(self.run.skin),
        }


# --------------------------------------------------------------------------------------------
# Error messages
# --------------------------------------------------------------------------------------------


def _model_in(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside an annotation such as ``X``, ``list[X]`` or ``X | None``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The model that holds the keys at ``loc`` (list indices skipped)."""
    model: type[BaseModel] | None = RunConfig
    for part in loc:
        if isinstance(part, int):
            continue
        if model is None:
            return None
        field = None
        for name, info in model.model_fields.items():
            if part in (name, info.alias):
                field = info
                break
        if field is None:
            return None
        model = _model_in(field.annotation)
    return model


def _allowed_keys(model: type[BaseModel]) -> list[str]:
    return [info.alias or name for name, info in model.model_fields.items()]


def _short_repr(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _problems_from(exc: ValidationError) -> list[tuple[str, str]]:
    problems: list[tuple[str, str]] = []
    for err in exc.errors(include_url=False):
        loc = tuple(err["loc"])
        path = ".".join(str(part) for part in loc) or "(top level)"
        kind = err["type"]
        if kind == "extra_forbidden":
            parent = _model_at(loc[:-1])
            allowed = ", ".join(_allowed_keys(parent)) if parent is not None else "?"
            if len(loc) == 1:
                msg = f"unknown section; allowed sections are: {allowed}"
            else:
                msg = f"unknown key; allowed keys are: {allowed}"
        elif kind == "missing":
            msg = "missing required key"
        elif kind in ("model_type", "dict_type", "model_attributes_type"):
            got = _short_repr(err["input"])
            msg = f"must be a table (a [section] or {{key = value, ...}}), got {got}"
        elif kind == "too_short":
            ctx = err.get("ctx", {})
            msg = (
                f"must have at least {ctx.get('min_length')} items, "
                f"got {ctx.get('actual_length')}: {_short_repr(err['input'])}"
            )
        elif kind == "value_error":
            msg = str(err["msg"]).removeprefix("Value error, ")
        else:
            msg = str(err["msg"])
            if msg.startswith("Input should be "):
                msg = "must be " + msg.removeprefix("Input should be ")
            msg = f"{msg} (got {_short_repr(err['input'])})"
        # whole-config checks name their field as "section.key: message"
        named = re.match(r"^([a-z_]+\.[a-z_.\d]+): (.*)$", msg, re.S)
        if not loc and named:
            path, msg = named.group(1), named.group(2)
        problems.append((path, msg))
    return problems


# --------------------------------------------------------------------------------------------
# Load / dump
# --------------------------------------------------------------------------------------------


def parse_config(data: Mapping[str, Any], source: str | os.PathLike | None = None) -> RunConfig:
    """Validate a plain dict (as read from TOML) into a :class:`RunConfig`.

    Raises:
        ConfigError: listing every problem, one per line, ``<dotted.path>: <message>``.
    """
    try:
        return RunConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_problems_from(exc), source=source) from None


def load_config(path: str | os.PathLike) -> RunConfig:
    """Read and validate a TOML config file.

    Raises:
        ConfigError: the file is missing or unreadable, is not valid TOML (the message names the
            file and the line), or fails validation.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError([(str(path), "file not found")], source=path) from None
    except OSError as exc:
        raise ConfigError(
            [(str(path), f"cannot read the file: {exc.strerror or exc}")], source=path
        ) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            [(str(path), f"not UTF-8 text (byte {exc.start})")], source=path
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError([(str(path), f"invalid TOML: {exc}")], source=path) from None
    return parse_config(data, source=path)


#: Fields added after finished runs and caches first stored hashes of the configuration, each
#: with the value that reproduces the bits of before it existed. At that value a field is left
#: out of every stored hash (:func:`hash_view`), so adding it neither orphans a cache nor makes a
#: study or sweep folder refuse its finished rows; any other value is hashed as usual.
HASH_NEUTRAL: dict[tuple[str, str], Any] = {
    ("integrator", "pair_precision"): "double",
    ("protocol", "develop_tiles"): 1,
    ("protocol", "develop_confirm_window"): None,
}


def hash_view(data: Mapping[str, Any], section: str | None = None) -> dict[str, Any]:
    """A configuration dump (``model_dump(by_alias=True)``; or one ``section``'s dump) as the
    hashes see it: without the :data:`HASH_NEUTRAL` fields that hold their neutral value."""
    out = {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in data.items()}
    for (sec, key), neutral in HASH_NEUTRAL.items():
        target = out if section == sec else out.get(sec) if section is None else None
        if isinstance(target, dict) and key in target and target[key] == neutral:
            del target[key]
    return out


def run_identity(cfg: RunConfig) -> str:
    """What makes two runs the same run: the resolved configuration, seed included, without
    ``run.threads`` (the engine gives bitwise the same trajectory on any thread count). Used to
    resume a run folder only with its own configuration and to reuse a finished run."""
    data = hash_view(cfg.model_dump(mode="json", by_alias=True))
    data["run"].pop("threads", None)
    return json.dumps(data, sort_keys=True)


def dump_config(cfg: RunConfig, path: str | os.PathLike) -> Path:
    """Write the fully resolved config as TOML, atomically; returns the path.

    Keys use their TOML names (``lambda``), ``None`` values (an unset seed) are omitted, so
    ``load_config(dump_config(cfg, path)) == cfg``. The file is written to a temporary file in
    the same folder and moved into place with ``os.replace``.
    """
    path = Path(path)
    data = cfg.model_dump(mode="json", by_alias=True, exclude_none=True)
    payload = tomli_w.dumps(data).encode("utf-8")
    folder = path.parent if str(path.parent) else Path(".")
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(payload)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp_name, 0o644)  # mkstemp creates 0600; a config is not a secret
        os.replace(tmp_name, path)
    except BaseException:
        try:
            os.unlink(tmp_name)
        except FileNotFoundError:
            pass
        raise
    return path
