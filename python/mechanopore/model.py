"""From a configuration to what the engine needs: the model dict, the capsules placed in a
fluid state, their interior fill and their inside/outside labels (physics.md §5.1, §5.5).

Data flows one way: ``config`` → ``model`` → engine. A run, a transit and a quiescent reference
all insert capsules through :func:`insert_capsules`, so a capsule is the same object under
``mechanopore run``, ``mechanopore transit`` and the Python API.

Insertion of one capsule (centre c, ring of Nc beads on the circle of radius R0):

1. the beads and the centre bead are added (kind ``capsule``), with the local mean fluid
   velocity when ``velocity_field`` is set, else at rest;
2. interior [C ``capsule.interior``]: ``"kept"`` keeps the fluid particles that happen to lie
   inside the ring (the earlier protocol); ``"density"`` (default) makes their number
   round(ρ_local A_ring), A_ring the area of the bead polygon and ρ_local the density of the
   fluid at the capsule's position (``local_density``: the slab of half-width
   ``LOCAL_RADIUS_FACTOR`` R0 across the channel), so that the interior starts at the pressure
   of the fluid it is placed in (ρ at rest; more at the inlet of a developed flow through a
   narrow constriction, which holds the fluid back). Surplus particles nearest the ring are
   removed; missing ones are added at the interior points farthest from every particle (best of
   ``FILL_CANDIDATES`` uniform draws each, from a generator seeded by the run seed), with the
   local mean velocity plus Maxwell velocities and spins at kBT;
3. the fluid particles inside are labelled: they are the capsule's interior for the wrong-side
   count of an impermeable membrane, and with ``capsule.inner_gamma`` set they become the kind
   ``inner`` (the viscosity contrast; physics.md §5.5).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.path import Path as MplPath
from scipy.spatial import cKDTree

from mechanopore import geometry
from mechanopore.config import RunConfig

#: Kind indices of the engine model (``RunConfig.engine_model_with_capsules``).
FLUID, CAPSULE, INNER = 0, 1, 2
#: Uniform candidate points drawn per added interior particle (the farthest one is kept).
FILL_CANDIDATES = 32
#: Stream of the fill's generator (keeps it apart from the initial fill's).
FILL_STREAM = 0xF111
#: The fill's local density is measured in a slab of this many capsule radii on each side.
LOCAL_RADIUS_FACTOR = 1.5


@dataclass
class Inserted:
    """A fluid state with capsules inserted."""

    state: dict[str, np.ndarray]
    #: (centre id, bead ids) of each capsule.
    capsules: list[tuple[int, list[int]]]
    #: Identifiers of the fluid particles inside each capsule at insertion.
    interior: list[np.ndarray] = field(default_factory=list)
    #: Interior particles added (+) or removed (−) by the fill, per capsule.
    filled: list[int] = field(default_factory=list)


def ring(cfg: RunConfig, centre: tuple[float, float]) -> np.ndarray:
    """Bead positions (Nc, 2) of a capsule at rest: a regular polygon, CCW from +x."""
    nc = cfg.capsule.beads
    t = 2.0 * np.pi * np.arange(nc) / nc
    r = cfg.capsule.radius
    return np.stack([centre[0] + r * np.cos(t), centre[1] + r * np.sin(t)], axis=1)


def polygon_area(p: np.ndarray) -> float:
    """Shoelace area of a closed polygon (N, 2), positive counter-clockwise."""
    x, y = p[:, 0], p[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _unwrap(x: np.ndarray, cx: float, lx: float) -> np.ndarray:
    return cx + (x - cx + 0.5 * lx) % lx - 0.5 * lx


def _local_velocity(
    state: dict[str, np.ndarray], fluid: np.ndarray, points: np.ndarray, lx: float
) -> np.ndarray:
    """Mean fluid velocity within 1.5 rc of each point (zero where none)."""
    fx, fy = state["x"][fluid], state["y"][fluid]
    vel = np.zeros((len(points), 2))
    for k, (px, py) in enumerate(points):
        dx = (fx - px + 0.5 * lx) % lx - 0.5 * lx
        near = dx * dx + (fy - py) ** 2 < 1.5**2
        if near.any():
            vel[k] = state["vx"][fluid][near].mean(), state["vy"][fluid][near].mean()
    return vel


def local_density(cfg: RunConfig, state: dict[str, np.ndarray], centre: np.ndarray) -> float:
    """Fluid particles in the slab |x − x_c| < ``LOCAL_RADIUS_FACTOR`` R0 across the channel,
    per unit fluid area of the slab (the walls' share removed on a 0.25-rc grid): the density
    of the fluid at the capsule's position along the channel. A slab rather than a ring around
    the capsule: it holds three times more particles, so its count fluctuates less (a ring of
    width 5 rc around the capsule fluctuates by 1.4 % at rest, which moves the rest area by as
    much)."""
    lx, ly = cfg.channel.length, cfg.channel.height
    half = min(LOCAL_RADIUS_FACTOR * cfg.capsule.radius, 0.5 * lx)
    fluid = state["kind"] == FLUID
    dx = (state["x"][fluid] - centre[0] + 0.5 * lx) % lx - 0.5 * lx
    count = int(np.count_nonzero(np.abs(dx) < half))
    gx, gy = np.meshgrid(np.arange(-half + 0.125, half, 0.25), np.arange(0.125, ly, 0.25))
    pts = np.stack([np.mod(centre[0] + gx.ravel(), lx), gy.ravel()], axis=1)
    ok = geometry.in_fluid(pts, cfg.channel.to_geometry().walls, lx)
    area = 2.0 * half * ly * np.count_nonzero(ok) / len(pts)
    return count / area if area > 0 else cfg.system.density


def _fill_interior(
    cfg: RunConfig,
    state: dict[str, np.ndarray],
    beads: np.ndarray,
    rng: np.random.Generator,
    mean_velocity: np.ndarray,
) -> tuple[dict[str, np.ndarray], int]:
    """Sets the number of fluid particles inside ``beads`` to round(ρ_local A_ring)."""
    lx = cfg.channel.length
    cx, cy = beads.mean(axis=0)
    fluid = np.flatnonzero(state["kind"] == FLUID)
    px = _unwrap(state["x"][fluid], cx, lx)
    pts = np.stack([px, state["y"][fluid]], axis=1)
    path = MplPath(beads)
    inside = fluid[path.contains_points(pts)]
    rho = local_density(cfg, state, np.array([cx, cy]))
    target = int(round(rho * polygon_area(beads)))
    change = target - len(inside)
    if change < 0:
        # the surplus nearest the ring goes (they overlap the beads most)
        ip = np.stack([_unwrap(state["x"][inside], cx, lx), state["y"][inside]], axis=1)
        d = cKDTree(beads).query(ip)[0]
        drop = inside[np.argsort(d, kind="stable")[:-change]]
        keep = np.ones(len(state["x"]), dtype=bool)
        keep[drop] = False
        return {k: v[keep] for k, v in state.items()}, change
    if change == 0:
        return state, 0
    allp = np.stack([_unwrap(state["x"], cx, lx), state["y"]], axis=1)
    near = np.hypot(allp[:, 0] - cx, allp[:, 1] - cy) < cfg.capsule.radius + 2.0
    occupied = np.vstack([allp[near], beads])
    r_max = cfg.capsule.radius - 0.5
    added = []
    for _ in range(change):
        tree = cKDTree(occupied)
        r = r_max * np.sqrt(rng.random(FILL_CANDIDATES))
        t = 2.0 * np.pi * rng.random(FILL_CANDIDATES)
        cand = np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], axis=1)
        best = cand[int(np.argmax(tree.query(cand)[0]))]
        added.append(best)
        occupied = np.vstack([occupied, best])
    added = np.array(added)
    n = len(added)
    s = cfg.system
    vel = mean_velocity + rng.normal(0.0, np.sqrt(s.kbt / s.mass), size=(n, 2))
    spin = (
        rng.normal(0.0, np.sqrt(s.kbt / s.inertia), size=n) if cfg.integrator.spin else np.zeros(n)
    )
    next_id = int(state["id"].max()) + 1
    add = {
        "x": np.mod(added[:, 0], lx),
        "y": added[:, 1],
        "vx": vel[:, 0],
        "vy": vel[:, 1],
        "spin": spin,
        "id": np.arange(next_id, next_id + n, dtype=np.uint32),
        "kind": np.full(n, FLUID, dtype=np.uint8),
    }
    for k in ("fx", "fy", "torque"):
        if k in state:
            add[k] = np.zeros(n)
    return {k: np.concatenate([state[k], add[k]]).astype(state[k].dtype) for k in state}, change


def insert_capsules(
    cfg: RunConfig,
    state: dict[str, np.ndarray],
    *,
    seed: int,
    centres: list[list[float]] | None = None,
    velocity_field: bool = True,
) -> Inserted:
    """Inserts the capsules of ``cfg`` (or at ``centres``) into a fluid state (see the module
    docstring for the three steps). ``seed`` seeds the interior fill."""
    lx = cfg.channel.length
    centres = cfg.capsule.centres if centres is None else centres
    rng = np.random.default_rng([int(seed), FILL_STREAM])
    filled = []
    bead_sets = [ring(cfg, (c[0], c[1])) for c in centres]
    for beads in bead_sets:
        if cfg.capsule.interior == "density":
            fluid = state["kind"] == FLUID
            v = _local_velocity(state, fluid, beads.mean(axis=0)[None, :], lx)[0]
            state, change = _fill_interior(
                cfg, state, beads, rng, v if velocity_field else np.zeros(2)
            )
        else:
            change = 0
        filled.append(change)
    next_id = int(state["id"].max()) + 1 if len(state["id"]) else 0
    add: dict[str, list[np.ndarray]] = {k: [] for k in state}
    caps = []
    fluid = state["kind"] == FLUID
    for c, beads in zip(centres, bead_sets, strict=True):
        pts = np.vstack([beads, [c[0], c[1]]])
        n = len(pts)
        vel = _local_velocity(state, fluid, pts, lx) if velocity_field else np.zeros((n, 2))
        ids = np.arange(next_id, next_id + n, dtype=np.uint32)
        next_id += n
        add["x"].append(np.mod(pts[:, 0], lx))
        add["y"].append(pts[:, 1])
        add["vx"].append(vel[:, 0])
        add["vy"].append(vel[:, 1])
        add["spin"].append(np.zeros(n))
        add["id"].append(ids)
        add["kind"].append(np.full(n, CAPSULE, dtype=np.uint8))
        for k in ("fx", "fy", "torque"):
            if k in state:
                add[k].append(np.zeros(n))
        caps.append((int(ids[-1]), [int(i) for i in ids[:-1]]))
    out = {k: np.concatenate([state[k], *add[k]]) if add[k] else state[k] for k in state}
    out["id"] = out["id"].astype(np.uint32)
    out["kind"] = out["kind"].astype(np.uint8)
    interior = []
    fluid = np.flatnonzero(out["kind"] == FLUID)
    for beads in bead_sets:
        cx = beads.mean(axis=0)[0]
        pts = np.stack([_unwrap(out["x"][fluid], cx, lx), out["y"][fluid]], axis=1)
        inside = fluid[MplPath(beads).contains_points(pts)]
        interior.append(np.sort(out["id"][inside]))
        if cfg.capsule.inner_gamma is not None:
            out["kind"][inside] = INNER
    return Inserted(out, caps, interior, filled)


def interior_counts(
    engine: Any, labels: list[np.ndarray], centre_ids: list[int], capsule: int = 0
) -> tuple[int, int]:
    """(fluid particles inside the first capsule, particles on the wrong side of any): the wrong
    side counts interior particles now outside their ring plus outer ones now inside, against
    the labels taken at insertion (physics.md §5.5). The capsules are ``capsule``,
    ``capsule + 1``, … of the engine."""
    n_inside, wrong = 0, 0
    for k, (lab, centre) in enumerate(zip(labels, centre_ids, strict=True)):
        now = engine.inside_capsule(capsule + k)
        now = now[now != centre]
        if k == 0:
            n_inside = len(now)
        wrong += len(np.setdiff1d(now, lab, assume_unique=True)) + len(
            np.setdiff1d(lab, now, assume_unique=True)
        )
    return n_inside, wrong


def model_warnings(cfg: RunConfig) -> list[str]:
    """Combinations that run but deserve a line in the run's warnings."""
    out = []
    c = cfg.capsule
    if c.enabled and c.inner_gamma is not None and c.membrane == "permeable":
        out.append(
            "capsule.inner_gamma with the permeable membrane: the interior particles leave "
            "through the ring and take their dissipation with them, so the viscosity contrast "
            "fades (use membrane = 'impermeable')"
        )
    return out


def kinds(cfg: RunConfig) -> list[str]:
    """The particle kinds of a run of ``cfg`` (their GSD type names)."""
    if not cfg.capsule.enabled:
        return ["fluid"]
    return ["fluid", "capsule"] + (["inner"] if cfg.capsule.inner_gamma is not None else [])


def engine_model(cfg: RunConfig, seed: int, inserted: Inserted | None = None) -> dict[str, Any]:
    """The engine's model dict of ``cfg``: the fluid alone, or with the inserted capsules."""
    if inserted is None or not inserted.capsules:
        return cfg.engine_model(seed)
    return cfg.engine_model_with_capsules(seed, inserted.capsules)
