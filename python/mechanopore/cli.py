"""Command line: ``mechanopore run``, ``mechanopore check``, ``mechanopore bench``.

Errors in the input (configuration, an ``--out`` that is a file, ``--threads`` above
:data:`MAX_THREADS`) are printed as one clear message (no traceback) and exit with status 2; a run
that fails (blow-up) exits with status 1 and keeps its last good checkpoint; outputs that cannot
be written give one line ``error: cannot write PATH: reason`` and status 1. Texts from data
(exception messages, paths) are escaped, so their square brackets are printed as they are.
"""

from __future__ import annotations

import os
import secrets
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console
from rich.markup import escape

if TYPE_CHECKING:
    from mechanopore.studies.sweep import SweepResult

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="mechanopore: 2D finite-size DPD of capsules in microfluidic constrictions.",
)
# soft_wrap: long messages (paths) are not broken at 80 columns when output is not a terminal
err = Console(stderr=True, soft_wrap=True)
out = Console(soft_wrap=True)

#: Most engine threads accepted by ``--threads`` / ``--threads-per-run``: 4 x the CPUs of this
#: machine (more only oversubscribes the cores; a few more than the cores are still allowed so
#: that thread-count checks run on small machines).
MAX_THREADS = 4 * (os.cpu_count() or 1)
_THREADS_HELP = f"Engine threads (1 to 4 x CPUs = {MAX_THREADS})."


def _fail(message: str, code: int) -> typer.Exit:
    """Print one error line (``message`` is markup: escape what comes from data) and return the
    exit to raise."""
    err.print(message, highlight=False)
    return typer.Exit(code)


def _check_threads(value: int | None, option: str = "--threads") -> None:
    """Refuse a thread count above :data:`MAX_THREADS` (exit status 2)."""
    if value is not None and value > MAX_THREADS:
        raise _fail(
            f"[bold red]error[/]: {option} {value} is too many: the limit is {MAX_THREADS} "
            f"(4 x the {os.cpu_count() or 1} CPUs of this machine)",
            2,
        )


def _check_out(out_dir: Path) -> None:
    """Refuse an ``--out`` that names an existing file rather than a folder (exit status 2)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise _fail(
            f"[bold red]error[/]: --out {escape(str(out_dir))} is an existing file, not a "
            "folder: name a folder (new or existing)",
            2,
        )


def _write_error(exc: OSError, fallback: Path) -> typer.Exit:
    """One line for an operating-system error while writing outputs (exit status 1)."""
    where = exc.filename if exc.filename is not None else fallback
    reason = exc.strerror or str(exc)
    return _fail(f"[bold red]error[/]: cannot write {escape(str(where))}: {escape(reason)}", 1)


def _check_membrane(membrane: str) -> None:
    """Refuse a ``--membrane`` that is not a capsule membrane (exit status 2)."""
    from mechanopore.studies.paper import MEMBRANES

    if membrane not in MEMBRANES:
        raise _fail(
            f"[bold red]error[/]: --membrane {escape(membrane)}: choose one of "
            + ", ".join(MEMBRANES),
            2,
        )


def _load(config: Path):
    from mechanopore.config import ConfigError, load_config

    try:
        return load_config(config)
    except ConfigError as exc:
        raise _fail(f"[bold red]error in configuration[/]\n{escape(str(exc))}", 2) from None


@app.command()
def run(
    config: Path = typer.Argument(..., help="Run configuration (TOML)."),
    out_dir: Path = typer.Option(..., "--out", help="Run folder for the outputs."),
    steps: int | None = typer.Option(None, "--steps", min=0, help="Override run.steps."),
    threads: int | None = typer.Option(None, "--threads", min=1, help=_THREADS_HELP),
    seed: int | None = typer.Option(None, "--seed", min=0, max=2**32 - 1, help="Run seed."),
    fresh: bool = typer.Option(False, "--fresh", help="Ignore a checkpoint in the folder."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar."),
) -> None:
    """Run one simulation; resumes from OUT/checkpoint.npz when present (unless --fresh)."""
    from mechanopore.config import ConfigError
    from mechanopore.simulation import Simulation, SimulationError

    _check_threads(threads)
    _check_out(out_dir)
    cfg = _load(config)
    cfg = cfg.with_overrides(steps=steps, threads=threads)
    resuming = (out_dir / "checkpoint.npz").exists() and not fresh
    if seed is None and cfg.run.seed is None and not resuming:
        seed = secrets.randbelow(2**32)
        out.print(
            f"no seed given: using seed {seed} (recorded in {escape(str(out_dir / 'config.toml'))})"
        )
    try:
        sim = Simulation(
            cfg, out_dir, seed=seed, threads=threads, progress=progress, resume=not fresh
        )
        if sim.resumed:
            out.print(f"resuming from step {sim.step} of {cfg.run.steps}")
        summary = sim.run()
    except ConfigError as exc:
        raise _fail(f"[bold red]error in configuration[/]\n{escape(str(exc))}", 2) from None
    except SimulationError as exc:
        raise _fail(f"[bold red]run failed[/]: {escape(str(exc))}", 1) from None
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    for w in summary["warnings"]:
        err.print(f"[bold yellow]WARNING[/] {escape(str(w))}", highlight=False)
    a = summary["averages_second_half"]
    out.print(
        f"{summary['status']}: {summary['steps_done']} steps, N = {summary['n_particles']}, "
        f"{summary['wall_time_s']:.1f} s"
        + (
            f", {summary['ns_per_particle_step']:.0f} ns per particle-step"
            if summary["ns_per_particle_step"]
            else ""
        )
    )
    if a:
        out.print(
            f"second-half means: m<vx^2> = {a['kin_x']:.4f}, m<vy^2> = {a['kin_y']:.4f}, "
            f"I<w^2> = {a['kin_rot']:.4f}, p = {a['pressure']:.2f}"
        )
    out.print(
        f"outputs in {escape(str(out_dir))}: config.toml thermo.csv fields.npz trajectory.gsd "
        "checkpoint.npz summary.json"
    )
    if summary["status"] == "interrupted":
        out.print("interrupted: run the same command again to resume")
        raise typer.Exit(130)


@app.command()
def transit(
    config: Path = typer.Argument(
        ..., help="Transit configuration (TOML) with a \\[capsule] section."
    ),
    out_dir: Path = typer.Option(..., "--out", help="Run folder."),
    seed: int | None = typer.Option(None, "--seed", min=0, max=2**32 - 1, help="Run seed."),
    threads: int | None = typer.Option(None, "--threads", min=1, help=_THREADS_HELP),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar."),
) -> None:
    """One capsule transit (quiescent reference, developed flow, insertion, transit)."""
    from mechanopore.protocols.transit import run_transit
    from mechanopore.simulation import SimulationError

    _check_threads(threads)
    _check_out(out_dir)
    cfg = _load(config).with_overrides(threads=threads)
    if seed is None:
        seed = cfg.run.seed if cfg.run.seed is not None else secrets.randbelow(2**32)
        out.print(f"seed {seed}")
    try:
        s = run_transit(cfg, out_dir, seed=seed, progress=progress)
    except SimulationError as exc:
        raise _fail(f"[bold red]run failed[/]: {escape(str(exc))}", 1) from None
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    for w in s.get("warnings", []):
        err.print(f"[bold yellow]WARNING[/] {escape(str(w))}", highlight=False)
    out.print(
        f"{s['status']}: transit {s['transit_time']:.1f} tau in {s['wall_time_s']:.0f} s, "
        f"l0_q = {s['l0_q']:.4f}; outputs in {escape(str(out_dir))}"
    )


#: The executor options shared by ``study`` and ``sweep``.
SCHEDULER_OPTION = typer.Option(
    None, "--scheduler", help="Dask scheduler address to run on, e.g. tcp://host:8786."
)
CLUSTER_OPTION = typer.Option(
    None,
    "--cluster",
    help="Start a Dask cluster: slurm, pbs, sge, lsf, htcondor (dask-jobqueue) or local.",
)


@app.command()
def study(
    name: str = typer.Argument("paper", help="The study: 'paper' (Rajkamal & Vedantam 2021)."),
    quick: bool = typer.Option(False, "--quick", help="Small, minutes-long version."),
    seeds: int | None = typer.Option(None, "--seeds", min=1, help="Seeds per width."),
    out_dir: Path = typer.Option(Path("study"), "--out", help="Study folder."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Runs in parallel (one thread each)."),
    scheduler: str | None = SCHEDULER_OPTION,
    cluster: str | None = CLUSTER_OPTION,
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress display."),
    membrane: str = typer.Option(
        "permeable",
        "--membrane",
        help="Capsule membrane: permeable (the paper's) or impermeable (physics.md 5.5).",
    ),
    bending: float = typer.Option(
        0.0, "--bending", min=0.0, help="Ring bending constant k_b (the paper's 0)."
    ),
) -> None:
    """Run the paper's whole study (resumable) and write its report."""
    if name != "paper":
        raise _fail(f"[bold red]error[/]: unknown study '{escape(name)}'; available: paper", 2)
    _check_out(out_dir)
    from mechanopore.studies.executors import ExecutorError, make_executor
    from mechanopore.studies.paper import StudyError, run_study

    _check_membrane(membrane)
    if scheduler and cluster:
        raise _fail("[bold red]error[/]: --scheduler excludes --cluster", 2)
    try:
        executor = (
            make_executor(1 if scheduler else jobs, scheduler=scheduler, cluster=cluster)
            if scheduler or cluster
            else None
        )
    except ExecutorError as exc:
        raise _fail(f"[bold red]error[/]: {escape(str(exc))}", 2) from None
    try:
        res = run_study(
            out_dir,
            quick=quick,
            seeds=seeds,
            jobs=jobs,
            progress=progress,
            membrane=membrane,
            bending=bending,
            executor=executor,
        )
    except StudyError as exc:
        raise _fail(f"[bold red]error[/]: {escape(str(exc))}", 2) from None
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    finally:
        if executor is not None:
            executor.close()
    if res.get("interrupted"):
        err.print(
            f"interrupted after {res['wall_time_s'] / 60:.1f} min: {res['complete']} of "
            f"{res['runs']} runs complete; the running ones saved their checkpoints. Run the "
            "same command to resume.",
            highlight=False,
        )
        raise typer.Exit(130)
    runs_s = res.get("runs_wall_time_s", res["wall_time_s"])
    out.print(
        f"study finished in {res['wall_time_s'] / 60:.1f} min "
        f"(runs {runs_s / 60:.1f} min, report {res['wall_time_s'] - runs_s:.0f} s): "
        f"{res['runs']} runs, {res['complete']} complete, {len(res['incomplete'])} incomplete, "
        f"{len(res['failed'])} failed"
    )
    if res.get("report"):
        out.print(f"report: {escape(str(res['report']))}")
    if res.get("stages"):
        st = res["stages"]

        def dur(sec: float) -> str:
            return f"{sec:.0f} s" if sec < 120 else f"{sec / 60:.1f} min"

        parts = [
            f"{label} {dur(st[k]['seconds'])}"
            for k, label in (
                ("flow_development", "flow development"),
                ("quiescent", "quiescent references"),
                ("transit", "transits"),
                ("report", "report"),
            )
        ]
        out.print("time by stage (summed over the runs' workers): " + ", ".join(parts))
    if res["incomplete"]:
        names = escape(", ".join(map(str, res["incomplete"])))
        err.print(
            f"[bold yellow]incomplete runs[/]: {names} (the capsule did not reach its target; "
            "their warnings are in summary.json; the report uses them up to where they got "
            "and lists their status)",
            highlight=False,
        )
    if res["failed"]:
        failed = escape(", ".join(map(str, res["failed"])))
        raise _fail(f"failed runs: {failed} (see their summary.json)", 1)
    if res["incomplete"]:
        raise typer.Exit(1)


@app.command()
def shear(
    out_dir: Path = typer.Option(Path("shear"), "--out", help="Protocol folder (resumable)."),
    speeds: str | None = typer.Option(
        None, "--speeds", help="Wall speeds U, comma-separated (default 0.15,0.3,0.6,1.2)."
    ),
    membrane: str = typer.Option("impermeable", "--membrane", help="permeable or impermeable."),
    bending: float = typer.Option(0.0, "--bending", min=0.0, help="capsule.bending_constant."),
    quick: bool = typer.Option(False, "--quick", help="Small, minutes-long version."),
    seed: int = typer.Option(1, "--seed", min=0, max=2**32 - 1, help="Run seed."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bars."),
) -> None:
    """T-27: the capsule in simple shear beside a Stokes solution of the same capsule."""
    from dataclasses import replace

    from mechanopore.protocols import shear as proto
    from mechanopore.simulation import SimulationError

    _check_out(out_dir)
    _check_membrane(membrane)
    if speeds is None:
        values = list(proto.QUICK_SPEEDS if quick else proto.DEFAULT_SPEEDS)
    else:
        try:
            values = [float(v) for v in speeds.split(",") if v.strip()]
        except ValueError:
            values = []
        if not values or any(not (v > 0) for v in values):
            raise _fail(
                f"[bold red]error[/]: --speeds {escape(speeds)}: give positive wall speeds "
                "separated by commas, e.g. 0.3,0.6",
                2,
            )
    setup = replace(
        proto.QUICK_SETUP if quick else proto.FULL_SETUP,
        membrane=membrane,
        bending_constant=bending,
        seed=seed,
    )
    try:
        res = proto.shear_protocol(
            out_dir,
            values,
            setup,
            progress=progress,
            stokes_options=proto.QUICK_STOKES if quick else None,
        )
    except KeyboardInterrupt:
        raise _fail(
            f"interrupted; the finished runs are kept in {escape(str(out_dir))}: run the same "
            "command again to resume",
            130,
        ) from None
    except SimulationError as exc:
        raise _fail(f"[bold red]run failed[/]: {escape(str(exc))}", 1) from None
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    out.print(
        f"flow curve eta = {res.flow_curve_k:.3g} rate^({res.flow_curve_n - 1:.3g}) "
        f"(Poiseuille, f = {setup.poiseuille_force:g})"
    )
    out.print(escape(res.table()), highlight=False)
    out.print(f"outputs in {escape(str(out_dir))} (shear.json, shear.md)")


@app.command()
def sweep(
    sweep_file: Path = typer.Argument(..., help="Sweep definition (TOML)."),
    out_dir: Path = typer.Option(..., "--out", help="Sweep folder (resumable)."),
    jobs: int = typer.Option(
        1, "--jobs", min=1, help="Local worker processes (or cluster workers with --cluster)."
    ),
    scheduler: str | None = SCHEDULER_OPTION,
    cluster: str | None = CLUSTER_OPTION,
    threads_per_run: int = typer.Option(
        1,
        "--threads-per-run",
        min=1,
        help=f"Engine threads of each run (1 to 4 x CPUs = {MAX_THREADS}).",
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress display."),
    reuse: list[Path] = typer.Option(
        [],
        "--reuse",
        help="Folder (a study, another sweep) whose complete runs of identical configuration "
        "and seed are copied instead of recomputed; may be given more than once.",
    ),
) -> None:
    """Run a parameter sweep: every point and seed in its own folder, rows gathered as they
    finish into results.csv; a rerun skips finished runs."""
    from mechanopore.studies.sweep import SweepConfigError, SweepError, run_sweep

    if scheduler and (cluster or jobs != 1):
        raise _fail("[bold red]error[/]: --scheduler excludes --cluster and --jobs", 2)
    _check_threads(threads_per_run, "--threads-per-run")
    _check_out(out_dir)
    try:
        res = run_sweep(
            sweep_file,
            out_dir,
            jobs=jobs,
            scheduler=scheduler,
            cluster=cluster,
            progress=progress,
            threads_per_run=threads_per_run,
            reuse=reuse,
        )
    except SweepConfigError as exc:
        raise _fail(f"[bold red]error in sweep[/]\n{escape(str(exc))}", 2) from None
    except SweepError as exc:
        raise _fail(f"[bold red]error[/]: {escape(str(exc))}", 2) from None
    except OSError as exc:
        raise _write_error(exc, out_dir) from None
    _print_sweep_table(res)
    out.print(
        f"results: {escape(str(res.results_csv))} (per run); report (and summary.csv, every "
        f"statistic per point): mechanopore report {escape(str(out_dir))}"
    )
    if res.interrupted:
        raise typer.Exit(130)
    if res.failed or res.incomplete:
        raise typer.Exit(1)


def _print_sweep_table(res: SweepResult) -> None:
    """Mean ± 95 % CI half-width of the headline metrics, a row per parameter point."""
    from rich.table import Table

    from mechanopore.report.sweep import summary_rows

    if res.table.empty or not (res.table["status"] == "complete").any():
        return
    agg = res.summary()
    headers, rows = summary_rows(agg, params=res.parameters, outputs=res.outputs)
    table = Table(title="mean ± 95 % CI over seeds", title_justify="left")
    for h in headers:
        table.add_column(h, justify="right", overflow="fold")
    for row in rows:
        table.add_row(*row)
    # a terminal gets its own width; a log file gets the whole table on one line per point
    (out if out.is_terminal else Console(width=240)).print(table)


@app.command()
def report(
    folders: list[Path] = typer.Argument(
        ..., help="A sweep folder, a study folder, or two or more study folders to compare."
    ),
    max_strain: float | None = typer.Option(
        None, "--max-strain", help="Viability limit on the maximum strain (fraction, e.g. 0.2)."
    ),
    out_dir: Path = typer.Option(
        Path("comparison"), "--out", help="Folder of a comparison of several studies."
    ),
    jobs: int | None = typer.Option(
        None,
        "--jobs",
        min=1,
        help="Processes drawing a study's animations beside its figures (default: one per "
        "CPU; 1: after them, in this process).",
    ),
) -> None:
    """Write the HTML report of a sweep or of a study, or the side-by-side comparison of two
    or more studies (e.g. the permeable and the impermeable membrane)."""
    if len(folders) > 1:
        missing = [f for f in folders if not (f / "study.json").exists()]
        if missing:
            raise _fail(
                f"[bold red]error[/]: {escape(str(missing[0]))} holds no study.json (a "
                "comparison takes study folders)",
                2,
            )
        _check_out(out_dir)
        from mechanopore.report.compare import build_comparison

        try:
            path = build_comparison(folders, out_dir)
        except ValueError as exc:
            raise _fail(f"[bold red]error[/]: {escape(str(exc))}", 2) from None
        except OSError as exc:
            raise _write_error(exc, out_dir) from None
        out.print(f"comparison: {escape(str(path))}")
        return
    folder = folders[0]
    try:
        if (folder / "sweep.json").exists():
            from mechanopore.report.sweep import build_sweep_report

            path = build_sweep_report(folder, max_strain=max_strain)
        elif (folder / "study.json").exists():
            from mechanopore.report import build_report

            path = build_report(folder, jobs=jobs)
        else:
            raise _fail(
                f"[bold red]error[/]: {escape(str(folder))} holds no sweep.json or study.json", 2
            )
    except KeyboardInterrupt:
        raise _fail(
            "interrupted; the report page was not written (the runs are untouched): run the "
            "same command again to build it",
            130,
        ) from None
    out.print(f"report: {escape(str(path))}")


@app.command()
def check(config: Path = typer.Argument(..., help="Run configuration (TOML).")) -> None:
    """Validate a configuration and print the resolved values."""
    import tomli_w

    cfg = _load(config)
    # plain text (no markup, no emoji codes, no wrapping): the output parses back as TOML
    out.out(tomli_w.dumps(cfg.model_dump(by_alias=True, exclude_none=True)), highlight=False)
    out.print("[green]configuration is valid[/]")


@app.command()
def bench(
    threads: str = typer.Option("1,2", "--threads", help="Comma-separated thread counts."),
    steps: int = typer.Option(1000, "--steps", min=10, help="Timed steps per case."),
    lammps: bool = typer.Option(True, "--lammps/--no-lammps", help="Also time LAMMPS."),
    sizes: bool = typer.Option(False, "--sizes", help="Also N = 1e4, 1e5, 1e6 (FDPD + walls)."),
    capsule: bool = typer.Option(
        False, "--capsule", help="Also a W = 12 capsule transit step per membrane."
    ),
    precision: str = typer.Option(
        "mixed",
        "--precision",
        help="Comma-separated pair precisions to time each case in (mixed, double; the first is "
        "the configuration's default).",
    ),
    rounds: int = typer.Option(
        3,
        "--rounds",
        min=1,
        help="Interleaved timings of every case and of LAMMPS per thread count; the medians "
        "are compared and the spread is printed.",
    ),
) -> None:
    """Time the engine (ns per particle-step) beside LAMMPS on the same 2D DPD fluid."""
    from mechanopore.bench import run_bench

    precisions = tuple(p.strip() for p in precision.split(",") if p.strip())
    bad = [p for p in precisions if p not in ("double", "mixed")]
    if bad or not precisions:
        raise _fail(
            f"[bold red]error[/]: --precision: each of {escape(precision)!r} must be "
            "double or mixed",
            2,
        )
    code = run_bench(
        [int(t) for t in threads.split(",")],
        steps,
        lammps,
        sizes,
        out,
        capsule,
        precisions,
        rounds,
    )
    raise typer.Exit(code)


def _sigterm(signum: int, frame: object) -> None:  # noqa: ARG001
    raise KeyboardInterrupt


def main() -> None:
    """Console entry point. SIGTERM (a cluster scheduler's stop) is handled like Ctrl-C."""
    import signal

    signal.signal(signal.SIGTERM, _sigterm)
    try:
        app()
    except KeyboardInterrupt:  # a second Ctrl-C during a chunk
        err.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":
    main()
