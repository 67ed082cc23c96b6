"""Benchmarks: the engine beside LAMMPS on the same 2D DPD fluid, as a ratio.

System (the LAMMPS deck in ``shared/bench/lammps``): 300 × 40 rc, ρ = 3 (N = 36 000), a = 50,
γ = 45, kBT = 0.1, Δt = 0.005, periodic in x and y. Cases:

- ``dpd``: standard DPD mode (γ⊥ = 0, spins off) — the same model as LAMMPS ``pair_style dpd``;
- ``fdpd``: full FDPD (γ⊥ = 45, spins), periodic;
- ``fdpd-walls``: full FDPD in the paper's straight channel (walls y = 0, 40), f = 0.06.

``--precision mixed,double`` times each case with the pair kernel in each precision
(``integrator.pair_precision``; physics.md §3.1), back to back on the same system.

``--capsule`` adds a capsule transit step: the paper's W = 12 constriction, f = 0.06, the capsule
inserted in the relaxed fluid at (35, 20), with the paper's permeable ring, the impermeable
membrane, and the impermeable membrane with bending (k_b = 5); the three are timed in
interleaved rounds and the median of each is printed with its cost over the permeable ring.

Each case is timed after a soft start and 200 warm-up steps; LAMMPS runs in the same invocation so
the ratio is taken on the same machine state. Timings are noisy (±5–10 %, far more on a shared
host): with ``--rounds R`` (default 3) every case of a thread count and LAMMPS are timed in R
interleaved rounds, the median is printed with the spread of the rounds ((max − min) / median),
and the ratios are of medians. A spread above ``NOISY_SPREAD`` is said, and so is a two-thread
step faster than ``SUPERLINEAR`` times the one-thread step's speed, which two cores cannot give:
the host took CPU time away during one of them, and that line's verdict is not to be trusted.
"""

from __future__ import annotations

import ctypes
import os
import re
import subprocess
import time
from pathlib import Path
from statistics import median
from typing import Any

from mechanopore.config import IntegratorConfig, parse_config
from mechanopore.engine import make_engine, run_steps, soft_start, state_of
from mechanopore.simulation import initial_state

#: The pair precision a run gets when its configuration names none (``integrator.pair_precision``).
DEFAULT_PRECISION: str = IntegratorConfig.model_fields["pair_precision"].default


def _config(case: str, lx: float, ly: float, precision: str = DEFAULT_PRECISION) -> Any:
    channel = {
        "kind": "straight" if case == "fdpd-walls" else "periodic",
        "length": lx,
        "height": ly,
    }
    data: dict[str, Any] = {"channel": channel, "flow": {"body_force": 0.0}}
    if case == "dpd":
        data["fluid"] = {"gamma_perp": 0.0}
        data["integrator"] = {"spin": False}
    if case == "fdpd-walls":
        data["flow"] = {"body_force": 0.06}
    data["integrator"] = data.get("integrator", {}) | {"pair_precision": precision}
    return parse_config(data)


#: The boxes of ``--sizes`` (FDPD with walls): N ≈ 10⁴, 10⁵ and 10⁶ at ρ = 3.
SIZES = ((100.0, 33.0), (1000.0, 33.0), (2500.0, 133.0))


def size_steps(steps: int, lx: float, ly: float) -> int:
    """Timed steps of a ``--sizes`` box: ``steps`` scaled to the particle-steps of a 100 × 33
    box, at least 20."""
    return max(20, int(steps * 3300 // (lx * ly)))


def _rss_bytes() -> int:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def _release_freed() -> bool:
    """Asks the C allocator to hand the memory freed so far back to the system (glibc's
    ``malloc_trim``); False where the C library has none. glibc keeps freed blocks of numpy's
    temporaries (a state's arrays, 82 B per particle at N = 10⁶) for reuse, so the RSS growth
    over an engine's construction depends on what the process freed before and how the
    allocator moved its thresholds; after the release it is the memory the engine holds."""
    try:
        trim = ctypes.CDLL(None).malloc_trim
    except (OSError, AttributeError):
        return False
    trim.argtypes = [ctypes.c_size_t]
    trim(0)
    return True


#: A spread of the rounds ((max − min) / median) above this is said: a noisy host.
NOISY_SPREAD = 0.10
#: Two threads faster than this times one thread's speed cannot be the engine on two cores.
SUPERLINEAR = 2.1


def _warm_engine(
    case: str, threads: int, lx: float, ly: float, precision: str
) -> tuple[Any, dict[str, Any]]:
    """An engine of one case after its soft start and 200 warm-up steps, and its memory."""
    cfg = _config(case, lx, ly, precision)
    released = _release_freed()
    rss0 = _rss_bytes()
    state = initial_state(cfg, seed=1)
    e = make_engine(cfg.engine_model(1), state, threads=threads)
    del state
    soft_start(e, cfg.integrator.dt, 0.1, 300)
    run_steps(e, 200, "warm-up")
    kept = rss = _rss_bytes() - rss0
    if released and _release_freed():
        rss = _rss_bytes() - rss0
    n = e.n
    return e, {
        "case": case,
        "precision": precision,
        "threads": threads,
        "N": n,
        # growth of this process's RSS once the allocator has handed back what was freed
        # (`_release_freed`; where it cannot, the growth as it is): the engine's memory
        "bytes_per_particle": rss / n,
        # the growth before that release (with the freed temporaries the allocator kept)
        "kept_bytes_per_particle": kept / n,
        # the engine's own buffers (their capacities)
        "buffer_bytes_per_particle": sum(b for _, b in e.heap_bytes()) / n,
    }


def _timed(e: Any, steps: int) -> float:
    """ns per particle-step of ``steps`` steps of ``e``."""
    t0 = time.perf_counter()
    e.run(steps)
    return (time.perf_counter() - t0) * 1e9 / (e.n * steps)


def _spread(values: list[float]) -> float:
    """(max − min) / median of the rounds (0 for one round)."""
    return (max(values) - min(values)) / median(values)


def time_engine(
    case: str,
    threads: int,
    steps: int,
    lx: float = 300.0,
    ly: float = 40.0,
    precision: str = DEFAULT_PRECISION,
) -> dict[str, Any]:
    """ns per particle-step of one case, the pair kernel in ``precision`` (one timing)."""
    e, row = _warm_engine(case, threads, lx, ly, precision)
    ns = _timed(e, steps)
    return row | {
        "steps": steps,
        "seconds": ns * e.n * steps * 1e-9,
        "ns_per_particle_step": ns,
        "kin_x": e.thermo()["kin_x"],
    }


def time_cases(
    cases: list[tuple[str, str]],
    threads: int,
    steps: int,
    rounds: int,
    lammps: bool,
) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """Every (case, precision) of ``cases`` on ``threads`` threads and, with ``lammps``, LAMMPS on
    as many ranks, in ``rounds`` interleaved rounds (LAMMPS first in each): the rows with the
    median ns per particle-step, the rounds and their spread, and LAMMPS's row likewise (None
    when it was not timed; with ``error`` when a round failed)."""
    built = [_warm_engine(case, threads, 300.0, 40.0, p) for case, p in cases]
    ours: list[list[float]] = [[] for _ in built]
    ref: list[float] = []
    error: str | None = None
    for _ in range(rounds):
        if lammps and error is None:
            r = time_lammps(threads, steps)
            if r is None:
                lammps = False
            elif "error" in r:
                error = r["error"]
            else:
                ref.append(r["ns_per_particle_step"])
        for (e, _row), times in zip(built, ours, strict=True):
            times.append(_timed(e, steps))
    rows = [
        row
        | {
            "steps": steps,
            "rounds": times,
            "spread": _spread(times),
            "ns_per_particle_step": median(times),
        }
        for (_e, row), times in zip(built, ours, strict=True)
    ]
    if error is not None:
        return rows, {"error": error}
    if not ref:
        return rows, None
    return rows, {
        "threads": threads,
        "rounds": ref,
        "spread": _spread(ref),
        "ns_per_particle_step": median(ref),
    }


def lammps_runner() -> Path | None:
    """The shared LAMMPS runner: $MECHANOPORE_LAMMPS_RUNNER or ../shared/bench/lammps/run.sh
    beside the repository."""
    env = os.environ.get("MECHANOPORE_LAMMPS_RUNNER")
    if env:
        return Path(env)
    root = Path(__file__).resolve().parents[2]
    cand = root.parent / "shared" / "bench" / "lammps" / "run.sh"
    return cand if cand.exists() else None


def lammps_home() -> Path:
    """The folder where the shared runner keeps its LAMMPS (run.sh's rule): $LAMMPS_BENCH_HOME,
    else $XDG_CACHE_HOME/mechanopore-lammps, else ~/.cache/mechanopore-lammps."""
    env = os.environ.get("LAMMPS_BENCH_HOME")
    if env:
        return Path(env)
    cache = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(cache) / "mechanopore-lammps"


def lammps_binary() -> Path | None:
    """A LAMMPS executable to run input decks with: $MECHANOPORE_LAMMPS_BINARY, else the ``lmp``
    of the package that the shared runner installs under :func:`lammps_home` (``venv/lib/
    python3*/site-packages/lammps/lmp``), else None. Nothing is installed here: run the runner
    once (``make bench``) to install it. Start it with :func:`lammps_env`'s environment."""
    env = os.environ.get("MECHANOPORE_LAMMPS_BINARY")
    if env:
        return Path(env) if Path(env).is_file() else None
    for cand in sorted((lammps_home() / "venv" / "lib").glob("python3*/site-packages/lammps/lmp")):
        if cand.is_file() and os.access(cand, os.X_OK):
            return cand
    return None


def lammps_env(binary: Path, threads: int = 1) -> dict[str, str]:
    """The environment to start ``binary`` in: the calling one with ``threads`` OpenMP threads
    and, for the runner's package, its virtual environment's ``lib`` folder (the MPI library the
    wheel links to) first on LD_LIBRARY_PATH."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    # <venv>/lib/python3.x/site-packages/lammps/lmp -> <venv>/lib
    up = binary.resolve().parents
    if len(up) > 3 and up[0].name == "lammps" and up[3].name == "lib":
        old = env.get("LD_LIBRARY_PATH")
        env["LD_LIBRARY_PATH"] = str(up[3]) + (f":{old}" if old else "")
    return env


def time_lammps(threads: int, steps: int) -> dict[str, Any] | None:
    runner = lammps_runner()
    if runner is None:
        return None
    proc = subprocess.run(
        ["bash", str(runner), "-s", "dpd", "-t", str(threads), "-n", str(steps)],
        capture_output=True,
        text=True,
    )
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("lammps ")]
    if proc.returncode != 0 or not line:
        return {"error": (proc.stderr or proc.stdout)[-500:]}
    kv = dict(re.findall(r"(\w+)=([^\s]+)", line[-1]))
    return {
        "threads": threads,
        "ns_per_particle_step": float(kv["ns_per_particle_step"]),
        "T_avg": float(kv.get("T_avg", "nan")),
    }


def _capsule_engine(membrane: str, kb: float, threads: int) -> Any:
    from mechanopore import model as model_builder

    cfg = parse_config(
        {
            "channel": {"kind": "constriction", "constriction_width": 12.0},
            "flow": {"body_force": 0.06},
            "capsule": {"enabled": True, "membrane": membrane, "bending_constant": kb},
            "run": {"threads": threads},
        }
    )
    m = cfg.engine_model(1)
    m["dt"] = cfg.integrator.dt * 0.1
    fluid = make_engine(m, initial_state(cfg, seed=1), threads=threads)
    run_steps(fluid, 300, "soft start")
    ins = model_builder.insert_capsules(cfg, state_of(fluid), seed=1)
    mc = model_builder.engine_model(cfg, 1, ins)
    e = make_engine(mc, ins.state, step=fluid.step, threads=threads)
    run_steps(e, 200, "warm-up")
    return e


#: The capsule transit-step cases of ``--capsule``: (name, membrane, k_b).
CAPSULE_CASES = (
    ("capsule-permeable", "permeable", 0.0),
    ("capsule-impermeable", "impermeable", 0.0),
    ("capsule-impermeable-bending", "impermeable", 5.0),
)


def time_capsule(threads: int, steps: int, rounds: int = 3) -> list[dict[str, Any]]:
    """ns per particle-step of a W = 12 transit step for each membrane, median of ``rounds``
    interleaved timings."""
    engines = {name: _capsule_engine(mem, kb, threads) for name, mem, kb in CAPSULE_CASES}
    times: dict[str, list[float]] = {name: [] for name in engines}
    for _ in range(rounds):
        for name, e in engines.items():
            t0 = time.perf_counter()
            e.run(steps)
            times[name].append((time.perf_counter() - t0) * 1e9 / (e.n * steps))
    base = median(times["capsule-permeable"])
    rows = []
    for name, e in engines.items():
        ns = median(times[name])
        rows.append(
            {
                "case": name,
                "threads": threads,
                "N": e.n,
                "ns_per_particle_step": ns,
                "cost_vs_permeable": ns / base - 1.0,
                "reflections_per_step": e.membrane_bounces()[0] / max(e.step, 1),
            }
        )
    return rows


def run_bench(
    threads: list[int],
    steps: int,
    lammps: bool,
    sizes: bool,
    console: Any,
    capsule: bool = False,
    precisions: tuple[str, ...] = (DEFAULT_PRECISION,),
    rounds: int = 3,
) -> int:
    """Prints a table of ns per particle-step and ratios to LAMMPS; returns an exit code.
    Each case runs once per pair precision in ``precisions``, in ``rounds`` interleaved rounds
    with LAMMPS (module docs)."""
    rows = []
    if lammps and lammps_runner() is None:
        # said on screen and in what the command prints, never dropped in silence
        console.print(
            "LAMMPS not found: no comparison in this run. The runner is shared/bench/lammps/"
            "run.sh beside the repository (it installs LAMMPS from the package registry into "
            "~/.cache/mechanopore-lammps on first use), or set MECHANOPORE_LAMMPS_RUNNER to a "
            "script with the same interface; --no-lammps skips the comparison."
        )
    cases = [(c, p) for c in ("dpd", "fdpd", "fdpd-walls") for p in precisions]
    noisy: list[str] = []
    for t in threads:
        found, ref = time_cases(cases, t, steps, rounds, lammps)
        if ref is not None and "error" in ref:
            console.print(f"LAMMPS failed: {ref['error']}")
            ref = None
        if ref is not None:
            console.print(
                f"lammps style=dpd threads={t} ns_per_particle_step="
                f"{ref['ns_per_particle_step']:.1f} rounds={len(ref['rounds'])} "
                f"spread={100 * ref['spread']:.0f}%"
            )
            if ref["spread"] > NOISY_SPREAD:
                noisy.append(f"LAMMPS on {t} rank(s)")
        for r in found:
            if ref:
                r["lammps_ns"] = ref["ns_per_particle_step"]
                r["speedup_vs_lammps_dpd"] = ref["ns_per_particle_step"] / r["ns_per_particle_step"]
            rows.append(r)
            if r["spread"] > NOISY_SPREAD:
                noisy.append(f"{r['case']} ({r['precision']}) on {t} thread(s)")
            console.print(
                f"mechanopore case={r['case']} precision={r['precision']} threads={t} "
                f"N={r['N']} ns_per_particle_step={r['ns_per_particle_step']:.1f}"
                + (
                    f" lammps_dpd_ns={r['lammps_ns']:.1f} speedup={r['speedup_vs_lammps_dpd']:.2f}x"
                    if ref
                    else ""
                )
                + f" spread={100 * r['spread']:.0f}%"
            )
    if noisy:
        console.print(
            f"noisy host: the rounds of {', '.join(noisy)} spread by more than "
            f"{100 * NOISY_SPREAD:.0f} %; the medians are printed, compare ratios of one run"
        )
    capsule_rows: list[dict[str, Any]] = []
    if capsule:
        for t in threads:
            for r in time_capsule(t, steps, rounds):
                capsule_rows.append(r)
                console.print(
                    f"mechanopore case={r['case']} threads={t} N={r['N']} "
                    f"ns_per_particle_step={r['ns_per_particle_step']:.1f} "
                    f"cost_vs_permeable={100 * r['cost_vs_permeable']:+.1f}%"
                )
    size_rows: list[dict[str, Any]] = []
    if sizes:
        for lx, ly in SIZES:
            r = time_engine("fdpd-walls", threads[0], size_steps(steps, lx, ly), lx, ly)
            size_rows.append(r)
            console.print(
                f"scaling N={r['N']} threads={threads[0]} "
                f"ns_per_particle_step={r['ns_per_particle_step']:.1f} "
                f"bytes_per_particle={r['bytes_per_particle']:.0f} "
                f"kept_bytes_per_particle={r['kept_bytes_per_particle']:.0f} "
                f"buffer_bytes_per_particle={r['buffer_bytes_per_particle']:.0f}"
            )
    for line in target_lines(rows, capsule_rows, size_rows):
        console.print(line)
    return 0


#: Issue 11's targets: (case, least speed-up over LAMMPS ``pair dpd`` on as many ranks).
SPEEDUP_TARGETS = (("dpd", 8.0), ("fdpd-walls", 5.0))
#: A capsule transit step (W = 12, permeable ring), 1 thread: at most this many ns.
CAPSULE_TARGET_NS = 50.0
#: Two threads against one on an idle machine: at least this speed-up.
THREADS_TARGET = 1.8
#: Memory at N = 10⁶: at most this many bytes per particle.
MEMORY_TARGET_B = 200.0


def target_lines(
    rows: list[dict[str, Any]],
    capsule_rows: list[dict[str, Any]],
    size_rows: list[dict[str, Any]],
) -> list[str]:
    """One line per target of issue 11 that this run measured: the value, and met or not."""

    def verdict(ok: bool) -> str:
        return "met" if ok else "NOT met"

    def label(case: str, precision: str) -> str:
        # the default precision keeps the plain case name
        return case if precision == DEFAULT_PRECISION else f"{case} ({precision})"

    out = []
    for case, want in SPEEDUP_TARGETS:
        for r in rows:
            if r.get("case") == case and "speedup_vs_lammps_dpd" in r:
                got = r["speedup_vs_lammps_dpd"]
                name = label(case, r.get("precision", DEFAULT_PRECISION))
                out.append(
                    f"target {name} >= {want:g}x LAMMPS on "
                    f"{r['threads']} thread(s): {got:.2f}x, {verdict(got >= want)}"
                )
    precisions = list(dict.fromkeys(r.get("precision", DEFAULT_PRECISION) for r in rows))
    for case in ("dpd", "fdpd-walls"):
        for precision in precisions:
            by_t = {
                r.get("threads"): r["ns_per_particle_step"]
                for r in rows
                if r.get("case") == case and r.get("precision", DEFAULT_PRECISION) == precision
            }
            if 1 in by_t and 2 in by_t:
                got = by_t[1] / by_t[2]
                line = (
                    f"target {label(case, precision)} 2 threads >= {THREADS_TARGET:g}x 1 thread: "
                    f"{got:.2f}x, {verdict(got >= THREADS_TARGET)} (on an idle machine)"
                )
                if got > SUPERLINEAR:
                    # two cores cannot give that: the host took CPU time during a round
                    line += (
                        f"; above {SUPERLINEAR:g}x, which two cores cannot give: the host took "
                        "CPU time from the one-thread runs, so this verdict is not to be trusted"
                    )
                out.append(line)
    for r in capsule_rows:
        if r["case"] == "capsule-permeable" and r["threads"] == 1:
            got = r["ns_per_particle_step"]
            out.append(
                f"target capsule transit step <= {CAPSULE_TARGET_NS:g} ns on 1 thread: "
                f"{got:.1f} ns, {verdict(got <= CAPSULE_TARGET_NS)}"
            )
    if size_rows:
        big = max(size_rows, key=lambda r: r["N"])
        got = big["bytes_per_particle"]
        besides = []
        if "kept_bytes_per_particle" in big:
            kept = big["kept_bytes_per_particle"]
            besides.append(f"; {kept:.0f} B before the allocator handed back freed memory")
        if big.get("buffer_bytes_per_particle"):
            besides.append(f"; the engine's buffers {big['buffer_bytes_per_particle']:.0f} B")
        out.append(
            f"target <= {MEMORY_TARGET_B:g} B per particle at N = {big['N']}: {got:.0f} B, "
            f"{verdict(got <= MEMORY_TARGET_B)}"
            # the RSS growth after the allocator's release is judged; the growth before it
            # and the engine's own buffers are said beside it
            + (f" (RSS growth{''.join(besides)})" if besides else "")
        )
    return out
