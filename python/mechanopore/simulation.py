"""`Simulation`: builds the engine from a validated config, runs it in chunks with the GIL
released, and drives the outputs of a run folder.

Run folder (every file written atomically, see `mechanopore.io.atomic`; at each checkpoint
``thermo.csv``, ``fields.npz`` and ``checkpoint.npz`` are written as one group, all staged
before the first is renamed, so a kill leaves a checkpoint and the tables as of its step):

- ``config.toml``   the resolved configuration, seed included — rerunning it reproduces the run;
- ``thermo.csv``    step, time, m⟨v_x²⟩, m⟨v_y²⟩, I⟨ω²⟩, virial pressure, momentum, wall crossings;
- ``trajectory.gsd`` frames every ``run.trajectory_every`` steps (2D HOOMD convention);
- ``fields.npz``    binned density, velocity, temperature and spin fields (raw sums and means);
- ``checkpoint.npz`` state + forces + step: a resumed run is bitwise identical to an uninterrupted
  one (the noise is a pure function of seed, step and particle ids, so no generator state);
- ``summary.json``  status, config, seed, versions, git commit, timings, averages, warnings.

Protocol of a fresh run: fill the fluid region uniformly at the density (``geometry.fill_fluid``),
Maxwell velocities and spins at kBT with zero total momentum, then ``run.soft_start_steps`` steps at
Δt·``soft_start_dt_factor`` (random starts overlap), then ``run.steps`` production steps at Δt with
the body force on. Steps in files count production steps from 0.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mechanopore import _core, geometry
from mechanopore import model as model_builder
from mechanopore.analysis.fields import field_means
from mechanopore.config import ConfigError, RunConfig, dump_config, load_config
from mechanopore.engine import (
    CHECKPOINT_KEYS,
    BlowUp,
    Driver,
    SimulationError,
    interrupt_flag,
    make_engine,
    state_of,
)
from mechanopore.io.atomic import (
    atomic_write_group,
    atomic_write_text,
    savez_bytes,
    write_json,
)
from mechanopore.io.layout import RunFolder
from mechanopore.io.progress import ProgressBar
from mechanopore.io.provenance import engine_mismatch, provenance, write_engine_stamp
from mechanopore.io.trajectory import TrajectoryWriter, truncate_after
from mechanopore.observers import THERMO_COLUMNS, Checkpoint, Progress, Thermo, Trajectory

__all__ = ["THERMO_COLUMNS", "Simulation", "SimulationError", "initial_state"]

#: Wall crossings per particle-step above which a run warns loudly (physics.md §4.5).
CROSSING_RATE_LIMIT = 1e-6


def initial_state(cfg: RunConfig, seed: int) -> dict[str, np.ndarray]:
    """Fluid filled uniformly at ``system.density`` with thermal velocities and spins, plus the
    linear profile between the walls when ``flow.initial_profile = "walls"``."""
    rng = np.random.default_rng([seed, 0x5E7])
    pos = geometry.fill_fluid(cfg.channel.to_geometry(), cfg.system.density, rng)
    n = len(pos)
    sv = np.sqrt(cfg.system.kbt / cfg.system.mass)
    vel = rng.normal(0.0, sv, size=(n, 2))
    vel -= vel.mean(axis=0)
    if cfg.flow.initial_profile == "walls":
        u_bottom, u_top = cfg.channel.wall_speeds
        vel[:, 0] += u_bottom + (u_top - u_bottom) * pos[:, 1] / cfg.channel.height
    if cfg.integrator.spin:
        spin = rng.normal(0.0, np.sqrt(cfg.system.kbt / cfg.system.inertia), size=n)
    else:
        spin = np.zeros(n)
    x = np.mod(pos[:, 0], cfg.channel.length)
    return {
        "x": np.ascontiguousarray(x),
        "y": np.ascontiguousarray(pos[:, 1]),
        "vx": np.ascontiguousarray(vel[:, 0]),
        "vy": np.ascontiguousarray(vel[:, 1]),
        "spin": spin,
        "id": np.arange(n, dtype=np.uint32),
        "kind": np.zeros(n, dtype=np.uint8),
    }


class Simulation:
    """One run of the FDPD engine with its outputs.

    Args:
        config: the validated configuration (``load_config``).
        out_dir: the run folder; created if missing.
        seed: the run seed (0 ≤ seed < 2³²); required unless ``config.run.seed`` is set or the
            folder holds a checkpoint to resume. A missing seed is an error: pick one and record it.
        threads: engine threads (default ``config.run.threads``).
        progress: show a rich progress bar with ETA.
        resume: continue from ``out_dir/checkpoint.npz`` when present.
    """

    def __init__(
        self,
        config: RunConfig,
        out_dir: str | Path,
        *,
        seed: int | None = None,
        threads: int | None = None,
        progress: bool = True,
        resume: bool = True,
    ):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.folder = RunFolder(self.out)
        seed = seed if seed is not None else config.run.seed
        self.progress = progress
        self.warnings: list[str] = []
        ckpt = self.folder.checkpoint
        self.resumed = bool(resume and ckpt.exists())
        if self.resumed:
            saved = load_config(self.folder.config)
            if seed is not None and seed != saved.run.seed:
                raise SimulationError(
                    f"{self.out} holds a run with seed {saved.run.seed}, not {seed}; "
                    "use another folder or --fresh"
                )
            self._check_same_run(config, saved)
            mismatch = engine_mismatch(self.out)
            if mismatch:
                raise SimulationError(
                    f"{self.out} holds a checkpoint of {mismatch}, which would not continue it "
                    "bitwise; use another folder or --fresh"
                )
            config = saved.with_overrides(
                steps=config.run.steps, threads=threads or config.run.threads
            )
            seed = saved.run.seed
        if seed is None:
            raise ConfigError([("run.seed", "a seed is required (0 <= seed < 2**32)")])
        self.cfg = config.with_overrides(seed=seed, threads=threads)
        self.seed = int(seed)
        self.warnings += model_builder.model_warnings(self.cfg)
        self.area = geometry.fluid_area(self.cfg.channel.to_geometry())
        self.kinds = model_builder.kinds(self.cfg)
        # the engine model: the fluid's until capsules are inserted after the soft start
        self.model = self.cfg.engine_model(self.seed)
        #: (centre id, bead ids) and interior labels of the capsules (none without [capsule])
        self.capsules: list[tuple[int, list[int]]] = []
        self.interior: list[np.ndarray] = []
        # membrane reflections before the last resume (the engine counts from its build)
        self.bounce_offset = np.zeros(3, dtype=np.int64)
        self.crossings_offset = 0
        self.soft_start_crossings = 0
        self.thermo = Thermo(
            self.cfg.run.thermo_every,
            self.cfg.run.steps,
            self.cfg.integrator.dt,
            self.area,
            self._crossings,
        )
        if self.resumed:
            self._restore(ckpt)
        else:
            self._fresh()

    # ----------------------------------------------------------------------------- set-up
    @staticmethod
    def _check_same_run(new: RunConfig, saved: RunConfig) -> None:
        a = new.model_dump()
        b = saved.model_dump()
        diffs = []
        for section in a:
            for key in a[section]:
                if section == "run" and key in ("steps", "threads", "seed"):
                    continue
                if a[section][key] != b[section][key]:
                    diffs.append(f"{section}.{key}")
        if diffs:
            raise SimulationError(
                "the folder holds a checkpoint of a different configuration (differs in "
                + ", ".join(diffs)
                + "); use another folder or --fresh"
            )

    def _make_engine(
        self, state: dict[str, np.ndarray], step: int, forces: bool, **model_kw: Any
    ) -> Any:
        """An engine of the run's current model; ``dt`` and ``body_force`` may be overridden
        (the soft start runs at a smaller step and without the body force)."""
        m = dict(self.model)
        if model_kw.get("dt") is not None:
            m["dt"] = model_kw["dt"]
        if model_kw.get("body_force") is not None:
            m["body_force"] = [model_kw["body_force"], 0.0]
        return make_engine(m, state, step=step, threads=self.cfg.run.threads, forces=forces)

    def _fields_grid(self) -> tuple[int, int]:
        ch = self.cfg.channel
        nx = max(1, round(ch.length / self.cfg.run.field_bin))
        ny = max(1, round(ch.height / self.cfg.run.field_bin))
        return nx, ny

    def _fresh(self) -> None:
        # the old checkpoint goes first: a fresh start stopped during its set-up must not leave
        # it behind, under the new config and stamp, for the next run to resume
        f = self.folder
        for path in (f.checkpoint, f.thermo, f.trajectory, f.fields, f.summary):
            path.unlink(missing_ok=True)
        # stamp before config: a folder with a config always has its stamp
        write_engine_stamp(self.out)
        dump_config(self.cfg, f.config)
        state = initial_state(self.cfg, self.seed)
        r = self.cfg.run
        self.engine = self._make_engine(
            state, 0, False, dt=self.cfg.integrator.dt * r.soft_start_dt_factor, body_force=0.0
        )
        if r.soft_start_steps:
            try:
                self.engine.run(r.soft_start_steps)
            except _core.BlowUpError as exc:
                raise SimulationError(f"soft start failed: {exc.args[0]}") from exc
        if self.cfg.capsule.enabled:
            # the rebuilt engine counts wall crossings from zero: keep the soft start's
            soft_crossings = int(self.engine.thermo()["wall_crossings"])
            self._insert_capsules()
        else:
            soft_crossings = 0
        try:
            self.engine.set_dt(self.cfg.integrator.dt)
            self.engine.set_body_force(self.cfg.flow.body_force, self.cfg.flow.body_force_y)
        except _core.ModelError as exc:
            raise SimulationError(str(exc.args[0])) from exc
        # crossings while the random start relaxes are reported apart from the production rate
        # (with capsules the soft start ran on the fluid's engine, counted in soft_crossings)
        engine_count = int(self.engine.thermo()["wall_crossings"])
        self.soft_start_crossings = soft_crossings + engine_count
        self.crossings_offset = -engine_count
        self.engine.enable_fields(*self._fields_grid(), r.fields_every)
        self.driver = Driver(self.engine, step=0, offset=self.engine.step)
        self.thermo.record(self.engine, 0)
        self._traj = self._open_trajectory("w")
        if self._traj is not None:
            self._traj.append(self.engine.snapshot(), 0)
        self._checkpoint()

    def _insert_capsules(self) -> None:
        """Places the capsules in the relaxed fluid (``model.insert_capsules``) and rebuilds
        the engine with them, at rest in the fluid (physics.md §6.1)."""
        ins = model_builder.insert_capsules(self.cfg, state_of(self.engine), seed=self.seed)
        self.model = model_builder.engine_model(self.cfg, self.seed, ins)
        self.capsules, self.interior = ins.capsules, ins.interior
        r = self.cfg.run
        self.engine = self._make_engine(
            ins.state,
            self.engine.step,
            False,
            dt=self.cfg.integrator.dt * r.soft_start_dt_factor,
            body_force=0.0,
        )

    def _restore(self, ckpt: Path) -> None:
        with np.load(ckpt) as z:
            state = {k: z[k] for k in CHECKPOINT_KEYS}
            engine_step = int(z["engine_step"])
            step = int(z["step"])
            self.thermo.rows = [list(map(float, row)) for row in z["thermo"]]
            self.crossings_offset = int(z["crossings"])
            self.soft_start_crossings = int(z["soft_start_crossings"])
            field_sums = np.ascontiguousarray(z["field_sums"], dtype=np.float64).ravel()
            field_samples = int(z["field_samples"])
            wall_time = float(z["wall_time"])
            if "model_json" in z.files:
                self.model = json.loads(str(z["model_json"]))
                bounds = np.concatenate([[0], np.cumsum(z["interior_counts"])]).astype(int)
                flat = z["interior_ids"]
                self.interior = [flat[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]
                self.capsules = [(c["centre_id"], c["bead_ids"]) for c in self.model["capsules"]]
                self.bounce_offset = np.asarray(z["membrane_bounces"], dtype=np.int64)
        self.engine = self._make_engine(state, engine_step, True)
        self.engine.enable_fields(*self._fields_grid(), self.cfg.run.fields_every)
        try:
            self.engine.restore_fields(field_sums, field_samples)
        except _core.StateError as exc:
            raise SimulationError(str(exc.args[0])) from exc
        self.driver = Driver(self.engine, step=step, offset=engine_step - step, wall_time=wall_time)
        every = self.cfg.run.trajectory_every
        if every:
            kept = truncate_after(self.folder.trajectory, step)
            expected = step // every + 1
            if kept < expected and self.folder.trajectory.exists():
                self.warnings.append(
                    f"trajectory.gsd was damaged on disk: {kept} of its {expected} frames up to "
                    f"step {step} could be read and were kept; the run continues from its "
                    "checkpoint"
                )
        self._traj = self._open_trajectory("a")

    def _open_trajectory(self, mode: str) -> TrajectoryWriter | None:
        if not self.cfg.run.trajectory_every:
            return None
        path = self.folder.trajectory
        if mode == "a" and not path.exists():
            mode = "w"
        s = self.cfg.system
        return TrajectoryWriter(
            path,
            self.cfg.channel.length,
            self.cfg.channel.height,
            self.kinds,
            s.mass,
            s.inertia,
            mode=mode,
        )

    # ----------------------------------------------------------------------------- state
    @property
    def step(self) -> int:
        """Production steps done."""
        return self.driver.step

    @property
    def wall_time(self) -> float:
        """Seconds spent in the engine over the whole run (resumes included)."""
        return self.driver.wall_time

    # ----------------------------------------------------------------------------- outputs
    def _crossings(self, engine: Any = None) -> int:
        return self.crossings_offset + int((engine or self.engine).thermo()["wall_crossings"])

    def _field_sums(self) -> tuple[np.ndarray, int]:
        f = self.engine.fields()
        sums = np.asarray(f["sums"]).reshape(f["n_kinds"], 7, f["nx"], f["ny"])
        return sums, int(f["samples"])

    def _tables(self, sums: np.ndarray, samples: int) -> list[tuple[Path, bytes]]:
        """thermo.csv and fields.npz as of now (``sums``, ``samples``: `_field_sums`), as (path,
        contents)."""
        s, ch = self.cfg.system, self.cfg.channel
        means = field_means(sums, samples, ch.length, ch.height, s.mass, s.inertia)
        fields = savez_bytes(sums=sums, samples=samples, kinds=self.kinds, **means)
        return [
            (self.folder.thermo, self.thermo.csv().encode("utf-8")),
            (self.folder.fields, fields),
        ]

    def _checkpoint(self) -> None:
        """The checkpoint and the tables as of it, written together (`atomic_write_group`): a
        kill while they are written leaves the previous checkpoint and its tables."""
        snap = self.engine.snapshot()
        sums, samples = self._field_sums()
        checkpoint = savez_bytes(
            **{k: snap[k] for k in CHECKPOINT_KEYS},
            engine_step=self.engine.step,
            step=self.step,
            seed=self.seed,
            thermo=self.thermo.table(),
            crossings=self._crossings(),
            soft_start_crossings=self.soft_start_crossings,
            field_sums=sums,
            field_samples=samples,
            wall_time=self.wall_time,
            **self._capsule_checkpoint(),
        )
        atomic_write_group([*self._tables(sums, samples), (self.folder.checkpoint, checkpoint)])

    def _capsule_checkpoint(self) -> dict[str, Any]:
        """What a resume needs of the capsules: the engine model (their topology) and the
        interior labels taken at insertion."""
        if not self.capsules:
            return {}
        return {
            "model_json": json.dumps(self.model),
            "interior_ids": np.concatenate(self.interior).astype(np.uint32),
            "interior_counts": np.array([len(v) for v in self.interior], dtype=np.int64),
            "membrane_bounces": self._bounces(),
        }

    def _bounces(self) -> np.ndarray:
        """(reflections, fallbacks, failures) off impermeable membranes over the whole run."""
        return np.add(self.bounce_offset, self.engine.membrane_bounces()).astype(np.int64)

    def _capsule_summary(self) -> dict[str, Any]:
        """Interior counts, wrong-side particles and membrane reflections at the end."""
        if not self.capsules:
            return {}
        caps = []
        for c, (centre, _) in enumerate(self.capsules):
            n_in, wrong = model_builder.interior_counts(
                self.engine, [self.interior[c]], [centre], capsule=c
            )
            caps.append(
                {
                    "centre_id": int(centre),
                    "interior_at_insertion": len(self.interior[c]),
                    "interior_now": n_in,
                    "wrong_side": wrong,
                }
            )
        reflections, fallbacks, failures = (int(v) for v in self._bounces())
        return {
            "capsules": caps,
            "membrane": self.cfg.capsule.membrane,
            "membrane_reflections": int(reflections),
            "membrane_reflection_fallbacks": int(fallbacks),
            "membrane_reflection_failures": int(failures),
        }

    def _summary(
        self, status: str, error: str | None = None, capsules: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        rows = self.thermo.table()
        half = rows[len(rows) // 2 :] if len(rows) else rows
        averages = (
            {c: float(half[:, k].mean()) for k, c in enumerate(THERMO_COLUMNS) if k in (2, 3, 4, 5)}
            if len(half)
            else {}
        )
        n = int(self.engine.n)
        crossings = self._crossings()
        rate = crossings / max(n * max(self.step, 1), 1)
        done = self.step
        summary = {
            "status": status,
            "error": error,
            "seed": self.seed,
            "steps_done": done,
            "steps_requested": self.cfg.run.steps,
            "time_done": done * self.cfg.integrator.dt,
            "n_particles": n,
            "fluid_area": self.area,
            "threads": self.cfg.run.threads,
            "wall_time_s": self.wall_time,
            "ns_per_particle_step": (self.wall_time * 1e9 / (n * done)) if done else None,
            "averages_second_half": averages,
            "wall_crossings": crossings,
            "soft_start_wall_crossings": self.soft_start_crossings,
            "wall_crossings_per_particle_step": rate,
            **(self._capsule_summary() if capsules is None else capsules),
            "warnings": self.warnings,
            "resumed": self.resumed,
            "config": self.cfg.model_dump(by_alias=True),
            "provenance": provenance(),
        }
        write_json(self.folder.summary, summary)
        return summary

    # ----------------------------------------------------------------------------- running
    def run(self) -> dict[str, Any]:
        """Runs to ``run.steps`` production steps (Ctrl-C or SIGTERM stops cleanly with a
        checkpoint) and returns the summary (also written to ``summary.json``).

        The outputs are observers of the driver, called in this order at their steps: the
        thermo row, the trajectory frame, the checkpoint (which writes the rows), the bar."""
        r = self.cfg.run
        bar = ProgressBar(
            self.progress,
            r.steps,
            f"[bold]FDPD[/] N={int(self.engine.n)}",
            "{task.completed:.0f}/{task.total:.0f} steps",
            completed=self.step,
        )
        self.thermo.end = r.steps
        observers: list[Any] = [self.thermo]
        if self._traj is not None:
            observers.append(Trajectory(self._traj, r.trajectory_every))
        observers += [Checkpoint(self._checkpoint, r.checkpoint_every), Progress(bar, self.n)]
        try:
            with interrupt_flag() as interrupted, bar:
                status = self.driver.run(r.steps, observers, interrupted)
        except BlowUp as exc:
            # the thermo rows up to the blow-up are kept (the checkpoint stays the last good
            # one): they show how it went
            atomic_write_text(self.folder.thermo, self.thermo.csv())
            self._summary("failed", str(exc))
            raise SimulationError(f"{exc}; the last good checkpoint is kept in {self.out}") from exc
        finally:
            if self._traj is not None:
                self._traj.close()
                self._traj = None
        rate = self._crossings() / max(int(self.engine.n) * max(self.step, 1), 1)
        if rate > CROSSING_RATE_LIMIT:
            self.warnings.append(
                f"wall crossings: {rate:.2e} per particle-step exceeds {CROSSING_RATE_LIMIT:g}"
                " — the walls leak; check dt, wall.a and the body force"
            )
        capsules = self._capsule_summary()
        if self.cfg.capsule.membrane == "impermeable":
            wrong = sum(c["wrong_side"] for c in capsules.get("capsules", []))
            if wrong:
                self.warnings.append(
                    f"impermeable membrane: {wrong} particles ended on the wrong side"
                )
        self._checkpoint()
        return self._summary(status, capsules=capsules)

    @property
    def n(self) -> int:
        return int(self.engine.n)
