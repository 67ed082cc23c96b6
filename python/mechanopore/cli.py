"""Command line: ``mechanopore run``, ``mechanopore check``, ``mechanopore bench``.

Errors in the input are printed as one clear message (no traceback) and exit with status 2; a run
that fails (blow-up) exits with status 1 and keeps its last good checkpoint.
"""

from __future__ import annotations

import secrets
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer
from rich.console import Console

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


def _load(config: Path):
    from mechanopore.config import ConfigError, load_config

    try:
        return load_config(config)
    except ConfigError as exc:
        err.print(f"[bold red]error in configuration[/]\n{exc}", highlight=False)
        raise typer.Exit(2) from None


@app.command()
def run(
    config: Path = typer.Argument(..., help="Run configuration (TOML)."),
    out_dir: Path = typer.Option(..., "--out", help="Run folder for the outputs."),
    steps: int | None = typer.Option(None, "--steps", min=0, help="Override run.steps."),
    threads: int | None = typer.Option(None, "--threads", min=1, help="Engine threads."),
    seed: int | None = typer.Option(None, "--seed", min=0, max=2**32 - 1, help="Run seed."),
    fresh: bool = typer.Option(False, "--fresh", help="Ignore a checkpoint in the folder."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar."),
) -> None:
    """Run one simulation; resumes from OUT/checkpoint.npz when present (unless --fresh)."""
    from mechanopore.config import ConfigError
    from mechanopore.simulation import Simulation, SimulationError

    cfg = _load(config)
    cfg = cfg.with_overrides(steps=steps, threads=threads)
    resuming = (out_dir / "checkpoint.npz").exists() and not fresh
    if seed is None and cfg.run.seed is None and not resuming:
        seed = secrets.randbelow(2**32)
        out.print(f"no seed given: using seed {seed} (recorded in {out_dir / 'config.toml'})")
    try:
        sim = Simulation(
            cfg, out_dir, seed=seed, threads=threads, progress=progress, resume=not fresh
        )
        if sim.resumed:
            out.print(f"resuming from step {sim.step} of {cfg.run.steps}")
        summary = sim.run()
    except ConfigError as exc:
        err.print(f"[bold red]error in configuration[/]\n{exc}", highlight=False)
        raise typer.Exit(2) from None
    except SimulationError as exc:
        err.print(f"[bold red]run failed[/]: {exc}", highlight=False)
        raise typer.Exit(1) from None
    for w in summary["warnings"]:
        err.print(f"[bold yellow]WARNING[/] {w}", highlight=False)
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
        f"outputs in {out_dir}: config.toml thermo.csv fields.npz trajectory.gsd "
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
    threads: int | None = typer.Option(None, "--threads", min=1, help="Engine threads."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar."),
) -> None:
    """One capsule transit (quiescent reference, developed flow, insertion, transit)."""
    from mechanopore.simulation import SimulationError
    from mechanopore.studies.transit import run_transit

    cfg = _load(config).with_overrides(threads=threads)
    if seed is None:
        seed = cfg.run.seed if cfg.run.seed is not None else secrets.randbelow(2**32)
        out.print(f"seed {seed}")
    try:
        s = run_transit(cfg, out_dir, seed=seed, progress=progress)
    except SimulationError as exc:
        err.print(f"[bold red]run failed[/]: {exc}", highlight=False)
        raise typer.Exit(1) from None
    for w in s.get("warnings", []):
        err.print(f"[bold yellow]WARNING[/] {w}", highlight=False)
    out.print(
        f"{s['status']}: transit {s['transit_time']:.1f} tau in {s['wall_time_s']:.0f} s, "
        f"l0_q = {s['l0_q']:.4f}; outputs in {out_dir}"
    )


@app.command()
def study(
    name: str = typer.Argument("paper", help="The study: 'paper' (Rajkamal & Vedantam 2021)."),
    quick: bool = typer.Option(False, "--quick", help="Small, minutes-long version."),
    seeds: int | None = typer.Option(None, "--seeds", min=1, help="Seeds per width."),
    out_dir: Path = typer.Option(Path("study"), "--out", help="Study folder."),
    jobs: int = typer.Option(2, "--jobs", min=1, help="Runs in parallel (one thread each)."),
    progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress display."),
) -> None:
    """Run the paper's whole study (resumable) and write its report."""
    if name != "paper":
        err.print(f"[bold red]error[/]: unknown study '{name}'; available: paper")
        raise typer.Exit(2)
    from mechanopore.studies.paper import run_study

    res = run_study(out_dir, quick=quick, seeds=seeds, jobs=jobs, progress=progress)
    out.print(
        f"study finished in {res['wall_time_s'] / 60:.1f} min: {res['runs']} runs, "
        f"{len(res['failed'])} failed"
    )
    if res.get("report"):
        out.print(f"report: {res['report']}")
    if res["failed"]:
        err.print("failed runs: " + ", ".join(res["failed"]) + " (see their summary.json)")
        raise typer.Exit(1)


@app.command()
def sweep(
    sweep_file: Path = typer.Argument(..., help="Sweep definition (TOML)."),
    out_dir: Path = typer.Option(..., "--out", help="Sweep folder (resumable)."),
    jobs: int = typer.Option(
        1, "--jobs", min=1, help="Local worker processes (or cluster workers with --cluster)."
    ),
    scheduler: str | None = typer.Option(
        None, "--scheduler", help="Dask scheduler address, e.g. tcp://host:8786."
    ),
    cluster: str | None = typer.Option(
        None,
        "--cluster",
        help="Start a Dask cluster: slurm, pbs, sge, lsf, htcondor (dask-jobqueue) or local.",
    ),
    threads_per_run: int = typer.Option(1, "--threads-per-run", min=1, help="Engine threads."),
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
        err.print("[bold red]error[/]: --scheduler excludes --cluster and --jobs")
        raise typer.Exit(2)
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
        err.print(f"[bold red]error in sweep[/]\n{exc}", highlight=False)
        raise typer.Exit(2) from None
    except SweepError as exc:
        err.print(f"[bold red]error[/]: {exc}", highlight=False)
        raise typer.Exit(2) from None
    _print_sweep_table(res)
    out.print(
        f"results: {res.results_csv} (per run); report (and summary.csv, every statistic per "
        f"point): mechanopore report {out_dir}"
    )
    if res.interrupted:
        raise typer.Exit(130)
    if res.failed:
        raise typer.Exit(1)


def _print_sweep_table(res: SweepResult) -> None:
    """Mean ± 95 % CI half-width of the headline metrics, a row per parameter point."""
    from rich.table import Table

    from mechanopore.studies.sweep_report import summary_rows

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
    folder: Path = typer.Argument(..., help="A sweep folder or a study folder."),
    max_strain: float | None = typer.Option(
        None, "--max-strain", help="Viability limit on the maximum strain (fraction, e.g. 0.2)."
    ),
) -> None:
    """Write the HTML report of a sweep (curves, bands, best width) or of a study."""
    if (folder / "sweep.json").exists():
        from mechanopore.studies.sweep_report import build_sweep_report

        path = build_sweep_report(folder, max_strain=max_strain)
    elif (folder / "study.json").exists():
        from mechanopore.report import build_report

        path = build_report(folder)
    else:
        err.print(f"[bold red]error[/]: {folder} holds no sweep.json or study.json")
        raise typer.Exit(2)
    out.print(f"report: {path}")


@app.command()
def check(config: Path = typer.Argument(..., help="Run configuration (TOML).")) -> None:
    """Validate a configuration and print the resolved values."""
    import tomli_w

    cfg = _load(config)
    out.print(tomli_w.dumps(cfg.model_dump(by_alias=True, exclude_none=True)), highlight=False)
    out.print("[green]configuration is valid[/]")


@app.command()
def bench(
    threads: str = typer.Option("1,2", "--threads", help="Comma-separated thread counts."),
    steps: int = typer.Option(1000, "--steps", min=10, help="Timed steps per case."),
    lammps: bool = typer.Option(True, "--lammps/--no-lammps", help="Also time LAMMPS."),
    sizes: bool = typer.Option(False, "--sizes", help="Also N = 1e4, 1e5, 1e6 (FDPD + walls)."),
) -> None:
    """Time the engine (ns per particle-step) beside LAMMPS on the same 2D DPD fluid."""
    from mechanopore.bench import run_bench

    code = run_bench([int(t) for t in threads.split(",")], steps, lammps, sizes, out)
    raise typer.Exit(code)


def main() -> None:
    """Console entry point."""
    try:
        app()
    except KeyboardInterrupt:  # a second Ctrl-C during a chunk
        err.print("interrupted")
        sys.exit(130)


if __name__ == "__main__":
    main()
