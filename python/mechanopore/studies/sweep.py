"""Parameter sweeps: ensembles of capsule transits over a grid of configuration values.

A sweep file names a base run configuration, the fields to vary and the seeds; every
(point, seed) pair is one run of the runner (by default
:func:`mechanopore.protocols.transit.run_transit`), followed by the metrics of that run (by
default :func:`mechanopore.analysis.transit.transit_metrics` of
:func:`mechanopore.analysis.transit.load_run`). physics.md §6.1 asks for at least three seeds per
configuration; :mod:`mechanopore.report.sweep` turns the rows into means with 95 %
confidence intervals and picks the best design under a strain limit.

A sweep file::

    base = "transit_w12.toml"        # run config; relative to this file
    seeds = [1, 2, 3]
    mode = "grid"                    # "grid": Cartesian product; "zip": i-th values together
    outputs = ["peak_pore_density", "peak_max_strain"]   # metric columns kept (default: all)
    max_strain = 0.25                # design limit used by the report (same units as the column)
    # objective = "integrated_pore_density"   # maximised by the report's design choice
    # strain_metric = "peak_max_strain"       # limited by max_strain
    # runner  = "mechanopore.protocols.transit:run_transit"
    # loader  = "mechanopore.analysis.transit:load_run"   ("" = pass the run folder)
    # metrics = "mechanopore.analysis.transit:transit_metrics"

    [parameters]                     # dotted path of a field of the base config -> values
    "channel.constriction_width" = [8.0, 12.0, 16.0]
    "flow.body_force" = [0.04, 0.06]

Keys in ``[parameters]`` may be quoted dotted paths (as above) or TOML dotted keys
(``channel.constriction_width = [...]``); both mean the same. Everything is checked before any
run starts: unknown keys, unknown field paths (with a suggestion), empty value lists or seeds,
and every point's configuration is validated, each problem naming the field and the point.

Output folder::

    OUT/sweep.json       the resolved sweep (points, slugs, seeds, options) and provenance
    OUT/sweep.toml       copy of the sweep file;  OUT/base.toml  the resolved base config
    OUT/runs/<slug>_s<seed>/   one folder per run (the runner's outputs)
    OUT/rows/<slug>_s<seed>.json   one result row per finished run (written atomically)
    OUT/results.csv      all rows (rewritten atomically after every run)
    OUT/flow_cache/      developed flow fields shared by the runs (runner-managed)

A row is written as soon as its run finishes, so an interrupted sweep loses nothing that has
finished; running the same sweep into the same folder again skips every run whose row says
``complete`` (and retries failed and interrupted ones, which resume from their checkpoints).
"""

from __future__ import annotations

import contextlib
import difflib
import hashlib
import itertools
import json
import os
import re
import shutil
import time
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mechanopore.config import ConfigError, RunConfig, dump_config, load_config, parse_config
from mechanopore.io.atomic import atomic_write_text, write_json
from mechanopore.io.results import META_COLUMNS
from mechanopore.studies.executors import (
    Executor,
    Interrupt,
    RunTask,
    make_executor,
    resolve_callable,
)
from mechanopore.studies.progress import RunsProgress
from mechanopore.studies.reuse import reuse_caches, reuse_runs
from mechanopore.studies.rows import RowSpec, RowStore, StoreError, config_hash, read_rows
from mechanopore.studies.schedule import expected_cost

__all__ = [
    "DEFAULT_LOADER",
    "DEFAULT_METRICS",
    "DEFAULT_RUNNER",
    "META_COLUMNS",
    "Sweep",
    "SweepConfig",
    "SweepConfigError",
    "SweepError",
    "SweepPoint",
    "SweepResult",
    "SweepRun",
    "load_sweep",
    "parse_sweep",
    "read_rows",
    "run_sweep",
    "suggest_path",
]

DEFAULT_RUNNER = "mechanopore.protocols.transit:run_transit"
DEFAULT_LOADER = "mechanopore.analysis.transit:load_run"
DEFAULT_METRICS = "mechanopore.analysis.transit:transit_metrics"

#: Fields a sweep may not vary, and why.
RESERVED_PATHS = {
    "run.seed": "the seed of each run is set by `seeds`, not swept as a parameter",
    "run.threads": "set by the executor (threads per run), not swept",
}

SEED_LIMIT = 2**32
_SLUG_MAX = 96


class SweepConfigError(ConfigError):
    """A sweep file could not be read or is invalid; ``str()`` lists ``path: message`` lines."""


class SweepError(RuntimeError):
    """A sweep cannot run into the given folder (e.g. it holds results of another sweep)."""


# ----------------------------------------------------------------------------- the TOML model


class SweepConfig(BaseModel):
    """The sweep file, as written (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False)

    base: str = Field(..., description="Base run config (TOML), relative to the sweep file.")
    parameters: dict[str, Any] = Field(
        default_factory=dict, description="Dotted field path -> list of values."
    )
    mode: Literal["grid", "zip"] = Field(
        "grid", description="'grid': Cartesian product; 'zip': the i-th values of every list."
    )
    seeds: list[int] = Field(..., description="Random seeds; every point is run once per seed.")
    outputs: list[str] | None = Field(
        None, description="Metric columns kept in results.csv (default: all)."
    )
    runner: str = Field(DEFAULT_RUNNER, description="'module:function' running one transit.")
    loader: str = Field(
        DEFAULT_LOADER, description="'module:function' loading a run folder ('' = the folder)."
    )
    metrics: str = Field(DEFAULT_METRICS, description="'module:function' run -> metrics dict.")
    max_strain: float | None = Field(
        None, gt=0, description="Design limit on peak_max_strain used by the report."
    )
    objective: str | None = Field(
        None,
        description=(
            "Metric the design maximises (report); default integrated_pore_density, else the "
            "first available of peak_pore_density, rho_integral, rho_peak."
        ),
    )
    strain_metric: str | None = Field(
        None,
        description="Metric limited by max_strain; default peak_max_strain (or max_strain_peak).",
    )
    flow_cache: bool = Field(True, description="Share developed flow fields between runs.")
    description: str = Field("", description="Free text, copied into the report.")


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"channel": {"constriction_width": [..]}}`` -> ``{"channel.constriction_width": [..]}``."""
    flat: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, prefix=f"{path}."))
        else:
            flat[path] = value
    return flat


def _pydantic_problems(exc: ValidationError) -> list[tuple[str, str]]:
    allowed = ", ".join(SweepConfig.model_fields)
    problems = []
    for err in exc.errors(include_url=False):
        loc = [str(p) for p in err["loc"]]
        path = ".".join(loc) or "(top level)"
        kind = err["type"]
        if kind == "extra_forbidden":
            close = difflib.get_close_matches(loc[-1], list(SweepConfig.model_fields), n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            msg = f"unknown key{hint} (allowed keys are: {allowed})"
        elif kind == "missing":
            msg = "missing required key"
        elif kind == "literal_error":
            msg = f"{err['msg'].replace('Input should be', 'must be')} (got {err['input']!r})"
        else:
            msg = str(err["msg"]).removeprefix("Value error, ")
            msg = msg.replace("Input should be", "must be")
            msg = f"{msg} (got {err['input']!r})"
        problems.append((path, msg))
    return problems


# --------------------------------------------------------------------------- resolved sweep


def _fmt_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (int, str)):
        return str(value)
    return json.dumps(value, separators=(",", ":"))


def _slug_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._=+-]+", "-", text).strip("-") or "x"


@dataclass(frozen=True)
class SweepPoint:
    """One parameter point: ``values`` (dotted path -> value), its folder slug and config."""

    index: int
    values: dict[str, Any]
    slug: str
    config: RunConfig = field(repr=False, compare=False)

    @property
    def label(self) -> str:
        """Human-readable, e.g. ``channel.constriction_width=8.0, flow.body_force=0.06``."""
        return ", ".join(f"{k}={_fmt_value(v)}" for k, v in self.values.items())


@dataclass(frozen=True)
class SweepRun:
    """One (point, seed) run; ``run_id = <point slug>_s<seed>`` is also its folder name."""

    point: SweepPoint
    seed: int

    @property
    def run_id(self) -> str:
        return f"{self.point.slug}_s{self.seed}"


@dataclass
class Sweep:
    """A validated sweep: its file, options, base config and every point's config."""

    source: Path | None
    config: SweepConfig
    base_path: Path
    base: RunConfig
    parameters: list[str]
    points: list[SweepPoint]

    @property
    def seeds(self) -> list[int]:
        return list(self.config.seeds)

    @property
    def runs(self) -> list[SweepRun]:
        """Every run, point-major (all seeds of point 0, then point 1, ...)."""
        return [SweepRun(p, s) for p in self.points for s in self.config.seeds]

    def parameter_values(self) -> dict[str, list[Any]]:
        """The distinct values of each parameter, in sweep order."""
        out: dict[str, list[Any]] = {p: [] for p in self.parameters}
        for point in self.points:
            for name, value in point.values.items():
                if value not in out[name]:
                    out[name].append(value)
        return out

    def describe(self) -> dict[str, Any]:
        """Plain-data description (written to ``sweep.json``)."""
        cfg = self.config
        return {
            "source": None if self.source is None else str(self.source),
            "base": str(self.base_path),
            "description": cfg.description,
            "mode": cfg.mode,
            "parameters": self.parameter_values(),
            "parameter_order": list(self.parameters),
            "seeds": list(cfg.seeds),
            "outputs": cfg.outputs,
            "runner": cfg.runner,
            "loader": cfg.loader or None,
            "metrics": cfg.metrics,
            "max_strain": cfg.max_strain,
            "objective": cfg.objective,
            "strain_metric": cfg.strain_metric,
            "flow_cache": cfg.flow_cache,
            "points": [{"index": p.index, "slug": p.slug, "values": p.values} for p in self.points],
            "n_runs": len(self.points) * len(cfg.seeds),
        }


def _leaf_paths(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_leaf_paths(value, f"{path}."))
        else:
            out[path] = value
    return out


def _similarity(a: str, b: str) -> float:
    """How alike a mistyped key is to a candidate key, also against its ``_``-parts."""
    best = difflib.SequenceMatcher(None, a, b).ratio()
    for token in b.split("_"):
        if len(token) >= 3:
            best = max(best, difflib.SequenceMatcher(None, a, token).ratio() - 0.05)
    return best


def suggest_path(path: str, known: Sequence[str]) -> str | None:
    """The known dotted path closest to a mistyped one (``None`` if nothing is close).

    The section is corrected first (``chanel`` -> ``channel``), then the field is compared with
    the section's fields, whole and by ``_``-separated parts, so ``channel.widht`` suggests
    ``channel.constriction_width`` rather than the more similar-looking ``channel.height``.
    """
    section, _, key = path.rpartition(".")
    sections = sorted({k.rpartition(".")[0] for k in known})
    if section and section not in sections:
        fixed = difflib.get_close_matches(section, sections, n=1, cutoff=0.6)
        if fixed:
            section = fixed[0]
    same_section = [k for k in known if k.rpartition(".")[0] == section]
    pool = same_section or list(known)
    scored = sorted(((_similarity(key, k.rpartition(".")[2]), k) for k in pool), reverse=True)
    if scored and scored[0][0] >= 0.6:
        return scored[0][1]
    # the right key in another section (e.g. flow.constriction_width)
    elsewhere = [k for k in known if k.rpartition(".")[2] == key]
    return elsewhere[0] if elsewhere else None


def _set_path(data: dict[str, Any], path: str, value: Any) -> None:
    node = data
    parts = path.split(".")
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def _coerce(value: Any, like: Any) -> Any:
    """TOML integers for float fields become floats, so ``8`` and ``8.0`` name the same point."""
    if isinstance(like, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def _config_hash(cfg: RunConfig) -> str:
    """Hash of a point's physics (:func:`mechanopore.studies.rows.config_hash`)."""
    return config_hash(cfg.model_dump(mode="json", by_alias=True))


def _point_slugs(points: list[dict[str, Any]]) -> list[str]:
    slugs = []
    for values in points:
        slug = "__".join(_slug_part(f"{k}={_fmt_value(v)}") for k, v in values.items())
        if len(slug) > _SLUG_MAX:
            digest = hashlib.sha256(json.dumps(values, sort_keys=True).encode()).hexdigest()
            slug = f"{slug[: _SLUG_MAX - 9]}-{digest[:8]}"
        slugs.append(slug)
    seen: dict[str, int] = {}
    for i, slug in enumerate(slugs):  # distinct values that sanitise alike
        if slug in seen:
            digest = hashlib.sha256(json.dumps(points[i], sort_keys=True).encode()).hexdigest()
            slugs[i] = f"{slug}-{digest[:8]}"
        seen[slugs[i]] = i
    return slugs


def parse_sweep(
    data: Mapping[str, Any],
    *,
    base_dir: str | os.PathLike = ".",
    source: str | os.PathLike | None = None,
    check_callables: bool = True,
) -> Sweep:
    """Validate a sweep given as a dict (as read from TOML) and resolve every point.

    Args:
        data: the sweep table.
        base_dir: folder that a relative ``base`` is relative to (the sweep file's folder).
        source: the sweep file, for messages and provenance.
        check_callables: import the runner, loader and metrics functions now (a typo then
            fails before anything runs); off for sweeps checked where they will not run.

    Raises:
        SweepConfigError: every problem found, one ``path: message`` line each.
    """
    try:
        cfg = SweepConfig.model_validate(dict(data))
    except ValidationError as exc:
        raise SweepConfigError(_pydantic_problems(exc), source=source) from None
    problems: list[tuple[str, str]] = []

    # ---- seeds
    if not cfg.seeds:
        problems.append(("seeds", "empty list: give at least one seed, e.g. seeds = [1, 2, 3]"))
    for i, seed in enumerate(cfg.seeds):
        if not 0 <= seed < SEED_LIMIT:
            problems.append((f"seeds[{i}]", f"must satisfy 0 <= seed < 2**32 (got {seed})"))
    dupes = sorted({s for s in cfg.seeds if cfg.seeds.count(s) > 1})
    if dupes:
        problems.append(("seeds", f"repeated seed(s) {dupes}: each seed once"))
    if cfg.outputs is not None:
        if not cfg.outputs:
            problems.append(("outputs", "empty list: leave `outputs` out to keep every metric"))
        repeated = sorted({o for o in cfg.outputs if cfg.outputs.count(o) > 1})
        if repeated:
            problems.append(("outputs", f"repeated name(s) {repeated}"))

    # ---- callables
    if check_callables:
        for name in ("runner", "loader", "metrics"):
            spec = getattr(cfg, name)
            if name == "loader" and not spec:
                continue
            try:
                resolve_callable(spec)
            except ValueError as exc:
                problems.append((name, str(exc)))
        if cfg.outputs:
            problems.extend(_check_outputs(cfg))

    # ---- base config
    base_path = Path(cfg.base).expanduser()
    if not base_path.is_absolute():
        base_path = (Path(base_dir) / base_path).resolve()
    base: RunConfig | None = None
    try:
        base = load_config(base_path)
    except ConfigError as exc:
        for path, msg in exc.problems:
            where = "base" if path == str(base_path) else f"base ({base_path.name}): {path}"
            problems.append((where, msg if where != "base" else f"{base_path}: {msg}"))

    # ---- parameters
    params = _flatten(cfg.parameters)
    if not params:
        problems.append(
            (
                "parameters",
                'empty grid: no parameters to sweep; add `"section.field" = [values]` under '
                "[parameters] (for an ensemble of one configuration, give one field with a "
                "single value)",
            )
        )
    base_dump = base.model_dump(by_alias=True) if base is not None else None
    leaves = _leaf_paths(base_dump) if base_dump is not None else {}
    names = list(params)
    for path, values in params.items():
        where = f"parameters.{path}"
        if path == "mode":
            problems.append((where, "`mode` is a top-level key of the sweep file, not a field"))
            continue
        if path in RESERVED_PATHS:
            problems.append((where, RESERVED_PATHS[path]))
            continue
        if not isinstance(values, list):
            problems.append(
                (where, f"must be a list of values, e.g. [{_fmt_value(values)}] (got {values!r})")
            )
            continue
        if not values:
            problems.append((where, "empty list of values: the grid would have no points"))
            continue
        if base_dump is None:
            continue
        if path not in leaves:
            prefixes = [k for k in leaves if k.startswith(f"{path}.")]
            if prefixes:
                problems.append(
                    (where, f"is a section, not a field; name a field such as {prefixes[0]}")
                )
                continue
            hint = suggest_path(path, list(leaves))
            msg = "no such field in the base config"
            problems.append((where, f"{msg}; did you mean {hint}?" if hint else msg))
            continue
        coerced = [_coerce(v, leaves[path]) for v in values]
        repeated = []
        for i, v in enumerate(coerced):
            if v in coerced[:i] and v not in repeated:
                repeated.append(v)
        if repeated:
            problems.append((where, f"repeated value(s) {repeated}: each value once"))
        params[path] = coerced

    if cfg.mode == "zip" and params:
        lengths = {p: len(v) for p, v in params.items() if isinstance(v, list)}
        if len(set(lengths.values())) > 1:
            problems.append(
                (
                    "parameters",
                    "mode = 'zip' needs lists of equal length; got "
                    + ", ".join(f"{p}: {n}" for p, n in lengths.items()),
                )
            )
    if problems:
        raise SweepConfigError(problems, source=source)

    # ---- points
    assert base_dump is not None
    lists = [params[n] for n in names]
    combos = (
        list(zip(*lists, strict=True)) if cfg.mode == "zip" else list(itertools.product(*lists))
    )
    point_values = [dict(zip(names, combo, strict=True)) for combo in combos]
    slugs = _point_slugs(point_values)
    points: list[SweepPoint] = []
    for i, (values, slug) in enumerate(zip(point_values, slugs, strict=True)):
        data_i = json.loads(json.dumps(base_dump))  # deep copy of plain data
        for path, value in values.items():
            _set_path(data_i, path, value)
        label = ", ".join(f"{k}={_fmt_value(v)}" for k, v in values.items())
        try:
            point_cfg = parse_config(data_i)
        except ConfigError as exc:
            for path, msg in exc.problems:
                where = f"parameters.{path}" if path in values else path
                problems.append((where, f"{msg} (at point {i}: {label})"))
            continue
        points.append(SweepPoint(i, values, slug, point_cfg))
    if problems:
        raise SweepConfigError(problems, source=source)
    return Sweep(
        source=None if source is None else Path(source),
        config=cfg,
        base_path=base_path,
        base=base,
        parameters=names,
        points=points,
    )


def _check_outputs(cfg: SweepConfig) -> list[tuple[str, str]]:
    """Check ``outputs`` against the metrics module's ``METRIC_NAMES``, where it declares them."""
    import importlib

    module_name = cfg.metrics.partition(":")[0] if ":" in cfg.metrics else ""
    if not module_name:
        module_name = cfg.metrics.rpartition(".")[0]
    try:
        known = getattr(importlib.import_module(module_name), "METRIC_NAMES", None)
    except ImportError:
        return []
    if not known:
        return []
    known = [str(k) for k in known]
    problems = []
    for i, name in enumerate(cfg.outputs or []):
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f"; did you mean {close[0]}?" if close else ""
            problems.append((f"outputs[{i}]", f"{name!r} is not a metric of {cfg.metrics}{hint}"))
    return problems


def load_sweep(path: str | os.PathLike, *, check_callables: bool = True) -> Sweep:
    """Read and validate a sweep file (see :func:`parse_sweep`).

    Raises:
        SweepConfigError: the file is missing, not TOML, or invalid (every problem listed).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SweepConfigError([(str(path), "file not found")], source=path) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepConfigError([(str(path), f"cannot read the file: {exc}")], source=path) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepConfigError([(str(path), f"invalid TOML: {exc}")], source=path) from None
    return parse_sweep(
        data, base_dir=path.resolve().parent, source=path, check_callables=check_callables
    )


# ------------------------------------------------------------------------------ result rows


class _Store(RowStore):
    """The row store (:mod:`mechanopore.studies.rows`) of one sweep folder, with the sweep's
    tasks and provenance."""

    def __init__(self, out: Path, sweep: Sweep, threads: int) -> None:
        self.sweep = sweep
        self.threads = threads
        self.runs = {r.run_id: r for r in sweep.runs}
        self.hashes = {p.index: _config_hash(p.config) for p in sweep.points}
        specs = [
            RowSpec(r.run_id, r.point.index, r.point.values, r.seed, self.hashes[r.point.index])
            for r in sweep.runs
        ]
        try:
            super().__init__(out, specs, sweep.parameters, sweep.config.outputs)
        except StoreError as exc:
            raise SweepError(str(exc)) from None

    def task(self, run: SweepRun) -> RunTask:
        cfg = run.point.config
        data = cfg.model_dump(mode="json", by_alias=True)
        data["run"]["seed"] = run.seed
        data["run"]["threads"] = self.threads
        sc = self.sweep.config
        return RunTask(
            run_id=run.run_id,
            folder=str(self.out / "runs" / run.run_id),
            seed=run.seed,
            config=data,
            runner=sc.runner,
            loader=sc.loader or None,
            metrics=sc.metrics,
            threads=self.threads,
            flow_cache=str(self.out / "flow_cache") if sc.flow_cache else None,
        )

    def write_provenance(self) -> None:
        import mechanopore

        info = self.sweep.describe()
        info["threads_per_run"] = self.threads
        info["mechanopore_version"] = getattr(mechanopore, "__version__", "unknown")
        info["updated_at"] = datetime.now(UTC).isoformat(timespec="seconds")
        info["config_hashes"] = {str(k): v for k, v in self.hashes.items()}
        write_json(self.out / "sweep.json", info)
        dump_config(self.sweep.base, self.out / "base.toml")
        src = self.sweep.source
        if src is not None and src.is_file():
            with contextlib.suppress(shutil.SameFileError, OSError):
                atomic_write_text(self.out / "sweep.toml", src.read_text(encoding="utf-8"))


# ---------------------------------------------------------------------------------- results


@dataclass
class SweepResult:
    """What :func:`run_sweep` did.

    Attributes:
        out_dir: the sweep folder.
        results_csv: ``out_dir/results.csv``.
        table: the rows of this sweep (as in ``results.csv``).
        total: runs in the sweep; complete / failed / interrupted / incomplete: rows with
        that status (incomplete: the runner ran to its step limit without reaching its goal);
        skipped: runs already complete before this call (not rerun);
        not_run: runs with no row (not started because the sweep was stopped);
        interrupted: the sweep was stopped by Ctrl-C;
        elapsed_s: wall time of this call; warnings: things worth telling the user;
        reused: run ids copied from complete runs of identical configuration (``reuse``).
        outputs: the sweep's ``outputs`` (the metric columns kept; ``None``: all).
    """

    out_dir: Path
    results_csv: Path
    table: pd.DataFrame
    parameters: list[str]
    total: int
    complete: int
    failed: int
    interrupted_runs: int
    skipped: int
    not_run: int
    interrupted: bool
    elapsed_s: float
    executor: str = ""
    warnings: list[str] = field(default_factory=list)
    reused: list[str] = field(default_factory=list)
    outputs: list[str] | None = None
    incomplete: int = 0

    @property
    def ok(self) -> bool:
        """Every run of the sweep is complete."""
        return self.complete == self.total

    def failures(self) -> pd.DataFrame:
        """Rows that did not complete (run_id, status, error)."""
        t = self.table
        return t.loc[t["status"] != "complete", ["run_id", "status", "error"]]

    def summary(self, confidence: float = 0.95) -> pd.DataFrame:
        """Per-point means and confidence intervals (:func:`mechanopore.report.sweep.aggregate`)."""
        from mechanopore.report.sweep import aggregate

        return aggregate(self.table, params=self.parameters, confidence=confidence)


# ------------------------------------------------------------------------------------ sweep


def _bar_weights(sweep: Sweep) -> tuple[dict[str, float] | None, dict[str, float] | None]:
    """The progress bar's weights and their development parts (``RunsProgress``): the
    expected costs where the runner is the transit, else none (every run counts one)."""
    if sweep.config.runner != DEFAULT_RUNNER:
        return None, None
    total, transit = _expected_costs(sweep), _expected_costs(sweep, develops=False)
    return total, {k: total[k] - transit[k] for k in total}


def _expected_costs(sweep: Sweep, develops: bool = True) -> dict[str, float]:
    """Each run's expected particle-steps for the progress bar (:func:`.schedule.expected_cost`;
    with the flow cache, a point's first seed develops its flow and the others reuse it; with
    ``develops`` false, no run's development)."""
    first = {r.point.index: r.seed for r in reversed(sweep.runs)}
    return {
        r.run_id: expected_cost(
            r.point.config,
            develops=develops and (not sweep.config.flow_cache or first[r.point.index] == r.seed),
        )
        for r in sweep.runs
    }


def run_sweep(
    sweep_path: str | os.PathLike | Sweep,
    out_dir: str | os.PathLike,
    *,
    jobs: int = 1,
    scheduler: str | Any | None = None,
    cluster: str | Any | None = None,
    progress: bool = True,
    threads_per_run: int = 1,
    interrupt: Interrupt | None = None,
    reuse: Sequence[str | os.PathLike] = (),
) -> SweepResult:
    """Run every (point, seed) of a sweep into ``out_dir``; resumable.

    Args:
        sweep_path: the sweep file (or a :class:`Sweep` from :func:`load_sweep`).
        out_dir: the sweep folder (created; reuse it to resume).
        jobs: local worker processes (default 1); with ``cluster``, workers/batch jobs to start.
        scheduler: Dask scheduler address ``"tcp://host:port"`` (or a ``distributed.Client``).
        cluster: ``"slurm"`` (dask-jobqueue; also ``"pbs"``, ``"sge"``, ``"lsf"``,
            ``"htcondor"``), ``"local"`` (a local Dask cluster), or a Dask cluster object.
        progress: show the rich progress line (and one line per failed run).
        threads_per_run: ``run.threads`` of each run and ``RAYON_NUM_THREADS`` (default 1).
        interrupt: the Ctrl-C flags (default: a fresh one, installed as the SIGINT handler
            while the sweep runs when called from the main thread).
        reuse: folders (a study, another sweep) searched for complete runs of identical
            configuration and seed; those are copied instead of recomputed, and their developed
            flows are copied into the flow cache (:mod:`mechanopore.studies.reuse`: a run
            folder is reusable when its runner wrote ``config.toml`` and a complete
            ``summary.json``, as the default runner does).

    Returns:
        A :class:`SweepResult`. Failing runs do not raise: they are rows with
        ``status = "failed"`` and the error. Ctrl-C does not raise either: the result has
        ``interrupted = True`` and every finished row is kept.

    Raises:
        SweepConfigError: the sweep file is invalid (before anything runs).
        SweepError: ``out_dir`` holds finished runs of a different configuration.
        ExecutorError: bad executor options, or the scheduler/cluster cannot be reached.

    The local executor starts its workers with the ``spawn`` method, which imports the main
    module again in every worker: a script that calls ``run_sweep`` must do so under
    ``if __name__ == "__main__":`` (the CLI and notebooks need nothing).
    """
    t0 = time.monotonic()
    sweep = sweep_path if isinstance(sweep_path, Sweep) else load_sweep(sweep_path)
    if isinstance(threads_per_run, bool) or not isinstance(threads_per_run, int):
        raise TypeError(f"threads_per_run must be an integer, got {threads_per_run!r}")
    if threads_per_run < 1:
        raise ValueError(f"threads_per_run must be >= 1, got {threads_per_run}")
    out = Path(out_dir).expanduser().resolve()
    out.mkdir(parents=True, exist_ok=True)
    store = _Store(out, sweep, threads_per_run)
    store.write_provenance()
    runs = sweep.runs
    skipped = sum(store.is_complete(r.run_id) for r in runs)
    # submitted seed-major: every point gets its first seed before any point gets a second, so
    # a sweep stopped part-way still spans the whole parameter range (the table keeps sweep order)
    seed_rank = {s: k for k, s in enumerate(sweep.seeds)}
    todo = sorted(
        (r for r in runs if not store.is_complete(r.run_id)),
        key=lambda r: (seed_rank[r.seed], r.point.index),
    )
    reused: dict[str, Path] = {}
    if reuse and todo:
        try:
            if sweep.config.flow_cache:
                reuse_caches(reuse, out / "flow_cache")
            reused = reuse_runs(
                ((t.run_id, t.config, t.folder) for t in map(store.task, todo)), reuse
            )
        except FileNotFoundError as exc:
            raise SweepError(str(exc)) from exc
        # the copied runs only need their rows: submit them first (stable sort)
        todo.sort(key=lambda r: r.run_id not in reused)
    results_csv = store.write_csv()
    warnings: list[str] = []
    if store.foreign:
        warnings.append(
            f"{store.foreign} row(s) in {out / 'rows'} belong to runs that are not in this "
            "sweep; they are left out of results.csv"
        )
    interrupt = interrupt or Interrupt()
    description = ""
    if todo:
        executor: Executor = make_executor(
            jobs=jobs, scheduler=scheduler, cluster=cluster, threads=threads_per_run
        )
        description = executor.describe()
        by_id = {r.run_id: r for r in todo}
        before = {r.run_id: "complete" for r in runs if store.is_complete(r.run_id)}
        display = RunsProgress(
            progress,
            f"sweep ({description})",
            out / "runs",
            [r.run_id for r in runs],
            before,
            *_bar_weights(sweep),
        )

        def on_result(task: RunTask, outcome: dict[str, Any]) -> None:
            run = by_id[task.run_id]
            row = store.record(run.run_id, outcome)
            display.finished(run.run_id, row["status"])
            if row["status"] != "complete":
                display.log(f"{row['status']}: {run.run_id}: {row['error']}")

        with executor, display, interrupt.installed():
            if skipped:
                display.log(f"{skipped} of {len(runs)} runs already complete in {out}; skipped")
            if reused:
                display.log(
                    f"{len(reused)} run(s) copied from complete runs of identical configuration "
                    "(see reused_from.json in their folders)"
                )
            tasks = [store.task(r) for r in todo]
            stop_noted = False

            def on_running(n: int) -> None:
                nonlocal stop_noted
                display.set_running(n)
                if interrupt.stop.is_set() and not stop_noted:
                    stop_noted = True
                    display.log(
                        "stopping: no new runs start; waiting for the running ones to return "
                        "(Ctrl-C again to abandon them; they resume on the next sweep)"
                    )

            executor.execute(tasks, on_result=on_result, on_running=on_running, interrupt=interrupt)
    table = store.table()
    statuses = table["status"].tolist() if len(table) else []
    complete = sum(s == "complete" for s in statuses)
    failed = sum(s == "failed" for s in statuses)
    interrupted_runs = sum(s == "interrupted" for s in statuses)
    incomplete = sum(s == "incomplete" for s in statuses)
    if sweep.config.outputs and complete:
        done_rows = [store.rows[r.run_id] for r in runs if store.is_complete(r.run_id)]
        missing = [
            m for m in sweep.config.outputs if not any(m in row["metrics"] for row in done_rows)
        ]
        if missing:
            warnings.append(
                f"outputs {missing} were not produced by {sweep.config.metrics} (columns empty)"
            )
    return SweepResult(
        out_dir=out,
        results_csv=results_csv,
        table=table,
        parameters=list(sweep.parameters),
        total=len(runs),
        complete=complete,
        failed=failed,
        interrupted_runs=interrupted_runs,
        incomplete=incomplete,
        skipped=skipped,
        not_run=len(runs) - len(table),
        interrupted=interrupt.stop.is_set(),
        elapsed_s=time.monotonic() - t0,
        executor=description,
        warnings=warnings,
        reused=sorted(reused),
        outputs=list(sweep.config.outputs) if sweep.config.outputs else None,
    )
