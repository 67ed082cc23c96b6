"""Unit tests for the named steps of mechanopore.analysis.transit and its typed result.

Every step run on its own must give exactly (bit for bit) the corresponding field of
``transit_metrics``; the result is a frozen :class:`TransitMetrics` that also reads as the
mapping the report and the sweep use (``m["scalars"]``, ``.get``, ``in``, keys).
No simulation runs: the run folders are written by ``synthetic_study``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from synthetic_study import NC, imposed_stretch_run, make_synthetic_study, write_run

from mechanopore.analysis.strain import WindowedStrain
from mechanopore.analysis.transit import (
    CONTRACT_ALIASES,
    METRIC_GROUPS,
    SCALAR_KEYS,
    TransitMetrics,
    beyond_fit_fraction,
    capsule_shapes,
    capsule_steady_shape,
    centroid_x,
    drift_series,
    event_strain_windows,
    event_strains,
    exchange_rates,
    load_run,
    metric_settings,
    pore_density_integral,
    run_flow_estimates,
    scalar_metrics,
    speed_series,
    speed_steadiness,
    speed_vs_x,
    strain_persistence,
    strain_series,
    strain_windows,
    transit_events,
    transit_metrics,
    transit_zone_speeds,
)

#: The keys of the former plain-dict result, in their order: the callers rely on these names.
FORMER_KEYS = (
    "name",
    "windows",
    "strain_series",
    "events",
    "event_strain",
    "entry_strain",
    "shapes",
    "speed",
    "speed_vs_x",
    "zones",
    "drift",
    "flow",
    "scalars",
    "settings",
)


def assert_same(a, b, path="value"):
    """Exact equality (NaN == NaN, same types, same key order, DataFrames incl. dtypes)."""
    assert type(a) is type(b), f"{path}: {type(a).__name__} != {type(b).__name__}"
    if isinstance(a, pd.DataFrame):
        assert list(a.columns) == list(b.columns), path
        pd.testing.assert_frame_equal(a, b, check_exact=True, obj=path)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, path
        np.testing.assert_array_equal(a, b, err_msg=path, strict=True)
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, dict):
        assert list(a) == list(b), f"{path}: keys {list(a)} != {list(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and math.isnan(a):
        assert math.isnan(b), f"{path}: {a!r} != {b!r}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("steps")
    study = make_synthetic_study(
        root / "study", widths=(12.0,), seeds=(1,), forces=(0.2,), steady_seeds=()
    )
    out = {
        "constriction": study / "runs" / "W12_s1",
        "stalled": study / "runs" / "W12_s2",  # the failed run: stops before the entry
        "straight": study / "runs" / "straight_f0.2_s1",
        "uniform": imposed_stretch_run(root / "uniform", eps_mean=0.05, tank_tread=True),
    }
    for n in (0, 1):
        beads = np.zeros((n, NC, 2))
        if n:
            th = 2 * np.pi * np.arange(NC) / NC
            beads[0] = 12 * np.column_stack([np.cos(th), np.sin(th)]) + [50.0, 20.0]
        out[f"frames{n}"] = write_run(
            root / f"d{n}",
            time=np.arange(n, dtype=float),
            beads=beads,
            width=12.0,
            force=0.06,
            seed=1,
        )
    return out


RUNS = ("constriction", "stalled", "straight", "uniform", "frames0", "frames1")


@pytest.mark.parametrize("which", RUNS)
@pytest.mark.parametrize("window", [2.0, 3.0])
def test_each_step_gives_its_field(folders, which, window):
    run = load_run(folders[which])
    m = transit_metrics(run, window=window)
    # the steps on their own (the centroid recomputed by each step that needs it)
    assert_same(centroid_x(run), m.speed["x"].to_numpy(), "centroid_x")
    windows = strain_windows(run, window)
    assert isinstance(windows, WindowedStrain)
    assert_same(windows, m.windows, "windows")
    series = strain_series(run, windows)
    assert_same(series, m.strain_series, "strain_series")
    events = transit_events(run)
    assert_same(events, m.events, "events")
    ev_windows = event_strain_windows(run, events, window)
    assert list(ev_windows) == ["entry", "front_entry", "middle", "exit"]
    assert_same(event_strains(ev_windows, run.nc), m.event_strain, "event_strain")
    assert_same(m.event_strain["entry"], m.entry_strain, "entry_strain")
    assert m.entry_strain is m.event_strain["entry"]
    assert_same(capsule_shapes(run, windows, ev_windows), m.shapes, "shapes")
    assert_same(capsule_steady_shape(run), m.shapes["steady"], "steady")
    assert_same(speed_series(run), m.speed, "speed")
    assert_same(speed_vs_x(run, window), m.speed_vs_x, "speed_vs_x")
    zones = transit_zone_speeds(run, events)
    assert_same(zones, m.zones, "zones")
    drift = drift_series(run)
    assert_same(drift, m.drift, "drift")
    flow = run_flow_estimates(run)
    assert_same(flow, m.flow, "flow")
    assert_same(metric_settings(run, window), m.settings, "settings")
    assert m.settings["window"] == window
    scalars = scalar_metrics(
        run,
        cx=centroid_x(run),
        series=series,
        entry=ev_windows["entry"],
        event_strain=event_strains(ev_windows, run.nc),
        shapes=capsule_shapes(run, windows, ev_windows),
        zones=zones,
        drift=drift,
        flow=flow,
    )
    assert_same(scalars, m.scalars, "scalars")
    assert m.name == run.name == m.scalars["name"]


@pytest.mark.parametrize("which", RUNS)
def test_scalar_steps_give_their_scalars(folders, which):
    run = load_run(folders[which])
    m = transit_metrics(run)
    s = m.scalars
    ser = m.strain_series
    assert_same(speed_steadiness(run), (s["speed_cv"], s["speed_trend"]))
    assert_same(exchange_rates(run), (s["exchange_rate"], s["n_inside_net_rate"]))
    assert_same(pore_density_integral(run, ser), (s["rho_integral"], s["rho_mean_transit"]))
    assert_same(
        strain_persistence(ser, run.regions), (s["eps_pos_baseline"], s["persistence_length"])
    )
    assert_same(beyond_fit_fraction(ser, run.regions, run.nc), s["frac_beyond_fit"])


def test_steps_recover_a_known_run(folders):
    """The steps' values themselves, on a circle of uniform 5 % stretch moving from x = 40 to
    250 rc at 0.7 rc/τ (a check that does not go through transit_metrics)."""
    run = load_run(folders["uniform"])
    cx = centroid_x(run)
    np.testing.assert_allclose(cx, np.linspace(40.0, 250.0, run.n_frames), atol=1e-9)
    windows = strain_windows(run)
    np.testing.assert_allclose(windows.avg_positive, 0.05, atol=1e-9)
    series = strain_series(run, windows)
    assert {"taylor_D", "D_xy", "rho_paper", "time"} <= set(series.columns)
    np.testing.assert_allclose(series["taylor_D"], 0.0, atol=1e-6)
    events = transit_events(run)
    assert events["entry"]["centroid_x"] == pytest.approx(140.0, abs=1.0)
    ev_windows = event_strain_windows(run, events)
    assert all(w is not None for w in ev_windows.values())
    np.testing.assert_allclose(event_strains(ev_windows, run.nc)["exit"], 0.05, atol=1e-9)
    zones = transit_zone_speeds(run, events)
    assert zones["constriction"] == pytest.approx(0.7, rel=1e-9)
    assert speed_steadiness(run)[0] == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(speed_vs_x(run)["speed"].dropna(), 0.7, rtol=1e-9)
    shapes = capsule_shapes(run, windows, ev_windows)
    assert list(shapes) == ["entry", "middle", "exit", "end", "steady"]
    assert shapes["steady"]["class"] == "circular"
    assert shapes["steady"]["segment_classes"] == ["circular"] * 4
    assert exchange_rates(run) == (0.0, 0.0)  # write_run's default n_inside is constant


def test_scalar_names_are_scalar_keys(folders):
    m = transit_metrics(load_run(folders["constriction"]))
    assert tuple(m.scalars) == SCALAR_KEYS
    assert len(set(SCALAR_KEYS)) == len(SCALAR_KEYS)
    for alias, key in CONTRACT_ALIASES.items():
        assert_same(m.scalars[alias], m.scalars[key], alias)
    # the constriction run reaches every event: its event scalars are numbers
    assert math.isfinite(m.scalars["eps_pos_entry"]) and m.scalars["shape_exit"] is not None


def test_result_is_a_frozen_typed_mapping(folders):
    m = transit_metrics(load_run(folders["constriction"]))
    assert isinstance(m, TransitMetrics) and isinstance(m, Mapping)
    assert METRIC_GROUPS == FORMER_KEYS
    assert tuple(f.name for f in dataclasses.fields(TransitMetrics)) == FORMER_KEYS
    assert tuple(m) == tuple(m.keys()) == FORMER_KEYS and len(m) == len(FORMER_KEYS)
    for key in FORMER_KEYS:
        assert key in m
        assert m[key] is getattr(m, key) is m.get(key)
    assert "nope" not in m and m.get("nope") is None and m.get("nope", 7) == 7
    with pytest.raises(KeyError):
        m["nope"]
    with pytest.raises(KeyError):
        m["keys"]  # a method, not a metric group
    d = m.as_dict()
    assert type(d) is dict and tuple(d) == FORMER_KEYS
    assert all(d[k] is m[k] for k in FORMER_KEYS)
    assert dict(m).keys() == d.keys() and [v is d[k] for k, v in m.items()] == [True] * len(d)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.scalars = {}  # type: ignore[misc]
    with pytest.raises(TypeError):
        m["scalars"] = {}  # type: ignore[index]


def test_the_callers_read_the_result(folders):
    """The report's record and the sweep's scalar extraction take the typed result as they took
    the dict."""
    from mechanopore.report.data import RunRecord
    from mechanopore.studies.executors import scalar_metrics as sweep_scalars

    m = transit_metrics(load_run(folders["constriction"]))
    rec = RunRecord({"name": "W12_s1", "status": "complete"}, metrics=m)
    assert rec.ok and rec.scalars == m.scalars and rec.scalars is not m.scalars
    row = sweep_scalars(m)
    assert row["name"] == m.name
    for key in ("rho_peak", "peak_pore_density", "exit_shape", "transit_time"):
        assert_same(row[key], m.scalars[key], key)
    # exactly what the former dict gave the sweep
    assert_same(row, sweep_scalars(m.as_dict()), "row")
