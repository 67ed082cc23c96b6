"""Unit tests for mechanopore.config: defaults, error messages, TOML round trip, engine model."""

from __future__ import annotations

import math
import pickle
from pathlib import Path

import numpy as np
import pytest

import mechanopore.config as config_module
from mechanopore.config import (
    ConfigError,
    IntegratorConfig,
    RunConfig,
    SystemConfig,
    WallConfig,
    dump_config,
    load_config,
    parse_config,
)

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
BAD = sorted((FIXTURES / "bad").glob("*.toml"))
GOOD = sorted((FIXTURES / "good").glob("*.toml"))

TOP_KEYS = {
    "lx",
    "ly",
    "periodic_y",
    "kbt",
    "dt",
    "lambda",
    "mass",
    "inertia",
    "noise",
    "pair_precision",
    "spin",
    "seed",
    "body_force",
    "kinds",
    "pairs",
    "wall",
    "polylines",
    "sort_every",
    "skin",
}
PAIR_KEYS = {"kind_a", "kind_b", "a", "gamma_par", "gamma_perp", "r_cut"}
WALL_KEYS = {"a", "gamma_par", "gamma_perp", "alpha", "r_cut", "lateral_weight"}
POLYLINE_KEYS = {"points", "fluid_side", "closed", "velocity"}


def expected_message(path: Path) -> str:
    first = path.read_text(encoding="utf-8").splitlines()[0]
    assert first.startswith("# expect: "), f"{path.name}: first line must be '# expect: ...'"
    return first.removeprefix("# expect: ").strip()


# --------------------------------------------------------------------------------------------
# Defaults
# --------------------------------------------------------------------------------------------


def test_defaults_are_the_papers_values():
    cfg = RunConfig()
    assert cfg.system.kbt == 0.1
    assert cfg.system.density == 3.0
    assert cfg.system.mass == 1.0
    assert cfg.system.inertia == 0.125
    for pair in (cfg.fluid, cfg.wall):
        assert pair.a == 50.0
        assert pair.gamma_par == 45.0
        assert pair.gamma_perp == 45.0
        assert pair.r_cut == 1.0
    assert cfg.wall.alpha == 1.0
    assert cfg.wall.lateral_weight == "single"
    ch = cfg.channel
    assert ch.kind == "straight"
    assert (ch.length, ch.height) == (300.0, 40.0)
    assert ch.constriction_width == 12.0
    assert (
        ch.inlet_length,
        ch.converging_length,
        ch.constriction_length,
        ch.diverging_length,
        ch.outlet_length,
    ) == (70.0, 70.0, 20.0, 70.0, 70.0)
    assert cfg.integrator.dt == 0.005
    assert cfg.integrator.lambda_ == 0.5
    assert cfg.integrator.noise == "uniform"
    assert cfg.integrator.pair_precision == "mixed"
    assert cfg.integrator.spin is True
    assert cfg.flow.body_force == 0.06
    assert cfg.flow.body_force_y == 0.0
    assert cfg.run.steps == 20000
    assert cfg.run.seed is None
    assert cfg.run.threads == 1
    assert cfg.run.sort_every == 50
    assert cfg.run.skin == 0.3
    assert parse_config({}) == cfg


def test_choice_fields_are_documented_as_c_decisions():
    fields = [
        (IntegratorConfig, "lambda_"),
        (IntegratorConfig, "noise"),
        (IntegratorConfig, "pair_precision"),
        (SystemConfig, "inertia"),
        (SystemConfig, "mass"),
        (WallConfig, "alpha"),
        (WallConfig, "lateral_weight"),
        (WallConfig, "a"),
    ]
    for model, name in fields:
        description = model.model_fields[name].description
        assert description and description.startswith("[C]"), (model.__name__, name)


def test_pair_precision_reaches_the_engine_and_a_bad_value_is_one_line():
    model = parse_config({"integrator": {"pair_precision": "mixed"}}).engine_model(seed=1)
    assert model["pair_precision"] == "mixed"
    with pytest.raises(ConfigError) as info:
        parse_config({"integrator": {"pair_precision": "f32"}})
    assert str(info.value) == ("integrator.pair_precision: must be 'double' or 'mixed' (got 'f32')")


def test_lambda_accepts_toml_key_and_python_name():
    assert parse_config({"integrator": {"lambda": 0.65}}).integrator.lambda_ == 0.65
    assert IntegratorConfig(lambda_=0.3).lambda_ == 0.3


# --------------------------------------------------------------------------------------------
# Errors
# --------------------------------------------------------------------------------------------


def test_there_are_bad_and_good_fixtures():
    assert len(BAD) >= 10
    assert len(GOOD) >= 5


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_fixture_is_rejected_with_its_message(path: Path):
    expected = expected_message(path)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    message = str(info.value)
    assert expected in message, f"{path.name}: {expected!r} not in\n{message}"
    # Every line is "<dotted.path>: <message>".
    for line in message.splitlines():
        head, sep, tail = line.partition(": ")
        assert sep and head and tail, line
        assert head == str(path) or " " not in head, line


def test_syntax_error_names_the_file_and_the_line():
    path = FIXTURES / "bad" / "syntax_error.toml"
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(path) in str(info.value)
    assert "line 4" in str(info.value)


def test_every_problem_is_listed_one_per_line():
    data = {
        "system": {"kbt": -1, "inertia": "heavy"},
        "fluid": {"gama": 4},
        "integrator": {"dt": 0.5},
        "run": {"seed": 2**32},
        "extra": {},
    }
    with pytest.raises(ConfigError) as info:
        parse_config(data)
    lines = str(info.value).splitlines()
    paths = [line.split(": ", 1)[0] for line in lines]
    assert sorted(paths) == sorted(
        ["system.kbt", "system.inertia", "fluid.gama", "integrator.dt", "run.seed", "extra"]
    )
    assert [p for p, _ in info.value.problems] == paths


def test_config_error_pickles():
    with pytest.raises(ConfigError) as info:
        parse_config({"system": {"kbt": 0}})
    again = pickle.loads(pickle.dumps(info.value))
    assert str(again) == str(info.value) == "system.kbt: must be greater than 0 (got 0)"
    assert again.problems == info.value.problems


def test_modules_do_not_use_the_native_core():
    package = Path(config_module.__file__).parent
    for name in ("config.py", "geometry.py"):
        assert "_core" not in (package / name).read_text(encoding="utf-8"), name


def test_missing_file_is_a_config_error(tmp_path: Path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match="file not found") as info:
        load_config(missing)
    assert str(missing) in str(info.value)


def test_top_level_must_be_a_table():
    with pytest.raises(ConfigError, match=r"^\(top level\): must be a table"):
        parse_config([1, 2])  # type: ignore[arg-type]


def test_python_sequences_are_accepted_for_points():
    walls = [
        {"points": ((0.0, 0.0), (20.0, 0.0)), "fluid_side": "left"},
        {"points": np.array([[20.0, 10.0], [0.0, 10.0]]), "fluid_side": "left"},
    ]
    cfg = parse_config(
        {"channel": {"kind": "polylines", "length": 20.0, "height": 10.0, "walls": tuple(walls)}}
    )
    assert cfg.channel.walls[1].points == [[20.0, 10.0], [0.0, 10.0]]


# --------------------------------------------------------------------------------------------
# Good fixtures and round trip
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", GOOD, ids=[p.stem for p in GOOD])
def test_good_fixture_loads_and_round_trips(path: Path, tmp_path: Path):
    cfg = load_config(path)
    out = dump_config(cfg, tmp_path / "resolved.toml")
    assert load_config(out) == cfg
    text = out.read_text(encoding="utf-8")
    assert "lambda = " in text and "lambda_" not in text
    has_seed = any(line.startswith("seed = ") for line in text.splitlines())
    assert has_seed == (cfg.run.seed is not None)
    assert [p.name for p in tmp_path.iterdir()] == ["resolved.toml"]  # no temp file left


def test_good_fixture_values():
    w12 = load_config(FIXTURES / "good" / "paper_constriction_w12.toml")
    assert w12 == RunConfig(channel={"kind": "constriction"}, run={"seed": 12345})
    w8 = load_config(FIXTURES / "good" / "paper_constriction_w8.toml")
    assert w8.channel.constriction_width == 8.0
    assert isinstance(w8.channel.constriction_width, float)
    bulk = load_config(FIXTURES / "good" / "periodic_bulk.toml")
    assert bulk.integrator.lambda_ == 0.65
    assert bulk.integrator.noise == "gaussian"


def test_dump_overwrites_atomically(tmp_path: Path):
    target = tmp_path / "cfg.toml"
    target.write_text("old contents", encoding="utf-8")
    cfg = RunConfig().with_overrides(steps=7, seed=3)
    assert dump_config(cfg, target) == target
    assert load_config(target) == cfg
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cfg.toml"]


def test_with_overrides_returns_a_validated_copy():
    base = RunConfig()
    new = base.with_overrides(steps=10, seed=42, threads=8)
    assert (new.run.steps, new.run.seed, new.run.threads) == (10, 42, 8)
    assert (base.run.steps, base.run.seed, base.run.threads) == (20000, None, 1)
    assert base.with_overrides() == base
    kept = new.with_overrides(steps=5)
    assert (kept.run.seed, kept.run.threads) == (42, 8)
    with pytest.raises(ConfigError, match="run.threads: must be greater than or equal to 1"):
        base.with_overrides(threads=0)
    with pytest.raises(ConfigError, match="run.seed: must be less than 4294967296"):
        base.with_overrides(seed=2**32)


# --------------------------------------------------------------------------------------------
# Engine model
# --------------------------------------------------------------------------------------------


def _check_engine_shape(model: dict) -> None:
    assert set(model) == TOP_KEYS
    assert model["kinds"] == ["fluid"]
    assert len(model["pairs"]) == 1
    assert set(model["pairs"][0]) == PAIR_KEYS
    assert set(model["wall"]) == WALL_KEYS
    for pl in model["polylines"]:
        assert set(pl) == POLYLINE_KEYS
        assert all(type(c) is float for point in pl["points"] for c in point)
        assert all(len(point) == 2 for point in pl["points"])
        assert pl["fluid_side"] in ("left", "right")
        assert type(pl["closed"]) is bool
    for key in ("lx", "ly", "kbt", "dt", "lambda", "mass", "inertia"):
        assert type(model[key]) is float, key
    for key in ("a", "gamma_par", "gamma_perp", "r_cut"):
        assert type(model["pairs"][0][key]) is float
    for key in ("a", "gamma_par", "gamma_perp", "alpha", "r_cut"):
        assert type(model["wall"][key]) is float
    assert all(type(f) is float for f in model["body_force"]) and len(model["body_force"]) == 2
    assert type(model["periodic_y"]) is bool
    assert type(model["spin"]) is bool
    assert type(model["seed"]) is int
    assert type(model["sort_every"]) is int


def test_engine_model_straight():
    model = RunConfig().engine_model(seed=7)
    _check_engine_shape(model)
    assert model["seed"] == 7
    assert (model["lx"], model["ly"], model["periodic_y"]) == (300.0, 40.0, False)
    assert model["body_force"] == [0.06, 0.0]
    assert model["lambda"] == 0.5
    assert model["noise"] == "uniform" and model["spin"] is True
    assert model["pair_precision"] == "mixed"
    assert model["pairs"][0] == {
        "kind_a": "fluid",
        "kind_b": "fluid",
        "a": 50.0,
        "gamma_par": 45.0,
        "gamma_perp": 45.0,
        "r_cut": 1.0,
    }
    assert model["wall"] == {
        "a": 50.0,
        "gamma_par": 45.0,
        "gamma_perp": 45.0,
        "alpha": 1.0,
        "r_cut": 1.0,
        "lateral_weight": "single",
    }
    assert model["polylines"] == [
        {
            "points": [[0.0, 0.0], [300.0, 0.0]],
            "fluid_side": "left",
            "closed": False,
            "velocity": [0.0, 0.0],
        },
        {
            "points": [[300.0, 40.0], [0.0, 40.0]],
            "fluid_side": "left",
            "closed": False,
            "velocity": [0.0, 0.0],
        },
    ]
    assert model["sort_every"] == 50
    assert model["skin"] == 0.3


def test_engine_model_constriction():
    cfg = load_config(FIXTURES / "good" / "paper_constriction_w12.toml")
    model = cfg.engine_model(seed=cfg.run.seed)
    _check_engine_shape(model)
    bottom, top = model["polylines"]
    assert bottom["points"] == [
        [0.0, 0.0],
        [70.0, 0.0],
        [140.0, 14.0],
        [160.0, 14.0],
        [230.0, 0.0],
        [300.0, 0.0],
    ]
    assert top["points"] == [[x, 40.0 - y] for x, y in reversed(bottom["points"])]


def test_engine_model_periodic():
    cfg = load_config(FIXTURES / "good" / "periodic_bulk.toml")
    model = cfg.engine_model(seed=0)
    _check_engine_shape(model)
    assert model["periodic_y"] is True
    assert model["polylines"] == []
    assert (model["lx"], model["ly"]) == (20.0, 20.0)
    assert model["noise"] == "gaussian"
    assert math.isclose(model["lambda"], 0.65)


def test_engine_model_polylines_and_variants():
    cfg = load_config(FIXTURES / "good" / "polylines_with_obstacle.toml")
    model = cfg.engine_model(seed=1)
    _check_engine_shape(model)
    assert [pl["closed"] for pl in model["polylines"]] == [False, False, True]
    variant = load_config(FIXTURES / "good" / "standard_dpd_double_weight.toml").engine_model(2)
    assert variant["spin"] is False
    assert variant["wall"]["lateral_weight"] == "double"
    assert variant["body_force"] == [-0.06, 0.01]


@pytest.mark.parametrize("seed", [-1, 2**32, True, 1.5])
def test_engine_model_rejects_bad_seed(seed):
    with pytest.raises((TypeError, ValueError)):
        RunConfig().engine_model(seed=seed)


def test_run_identity_counts_the_seed_and_not_the_threads(tmp_path):
    import json

    from mechanopore.config import dump_config, run_identity
    from mechanopore.protocols.transit import run_transit
    from mechanopore.simulation import SimulationError

    cfg = parse_config({"capsule": {"enabled": True}, "run": {"seed": 1, "threads": 1}})
    assert run_identity(cfg) == run_identity(cfg.with_overrides(threads=2))
    assert run_identity(cfg) != run_identity(cfg.with_overrides(seed=2))
    assert run_identity(cfg) != run_identity(
        parse_config({"capsule": {"enabled": True}, "flow": {"body_force": 0.07}}).with_overrides(
            seed=1, threads=1
        )
    )
    # a finished transit folder answers only for its own seed (no engine runs here)
    from mechanopore.io.provenance import write_engine_stamp

    write_engine_stamp(tmp_path)
    dump_config(cfg, tmp_path / "config.toml")
    (tmp_path / "summary.json").write_text(json.dumps({"status": "complete", "seed": 1}))
    assert run_transit(cfg.with_overrides(threads=2), tmp_path, seed=1)["seed"] == 1
    with pytest.raises(SimulationError, match="another configuration"):
        run_transit(cfg, tmp_path, seed=2)


def test_transit_folder_of_another_engine_version_is_refused(tmp_path, monkeypatch):
    import importlib
    import json

    from mechanopore import _core
    from mechanopore.config import dump_config
    from mechanopore.protocols import transit
    from mechanopore.simulation import SimulationError

    # the module (mechanopore.io exports its function of the same name)
    provenance = importlib.import_module("mechanopore.io.provenance")
    assert provenance.trajectory_version() == _core.TRAJECTORY_VERSION >= 1
    cfg = parse_config({"capsule": {"enabled": True}, "run": {"seed": 1, "threads": 1}})
    dump_config(cfg, tmp_path / "config.toml")
    (tmp_path / "summary.json").write_text(json.dumps({"status": "complete", "seed": 1}))
    # a folder from before the stamp holds version 1, another engine's than this one's
    assert provenance.folder_trajectory_version(tmp_path) == provenance.UNSTAMPED_VERSION == 1
    v = _core.TRAJECTORY_VERSION
    assert v != 1
    with pytest.raises(SimulationError, match=f"trajectory version 1; this engine's is {v}"):
        transit.run_transit(cfg, tmp_path, seed=1)
    # a stamp of this version answers
    provenance.write_engine_stamp(tmp_path)
    assert transit.run_transit(cfg, tmp_path, seed=1)["seed"] == 1
    # a stamp of another version: refused, naming both versions (no engine runs here)
    (tmp_path / provenance.ENGINE_STAMP).write_text(json.dumps({"trajectory_version": 99}))
    with pytest.raises(SimulationError, match=f"trajectory version 99; this engine's is {v}"):
        transit.run_transit(cfg, tmp_path, seed=1)
    (tmp_path / provenance.ENGINE_STAMP).write_text("{not json")
    assert provenance.folder_trajectory_version(tmp_path) is None
    with pytest.raises(SimulationError, match="trajectory version None"):
        transit.run_transit(cfg, tmp_path, seed=1)
    # the stamp written is this engine's
    provenance.write_engine_stamp(tmp_path)
    assert provenance.folder_trajectory_version(tmp_path) == _core.TRAJECTORY_VERSION
    # the cache names of developed flows and references depend on the engine version
    keys = (transit.flow_cache_key(cfg), transit.quiescent_cache_key(cfg))
    monkeypatch.setattr(transit, "trajectory_version", lambda: _core.TRAJECTORY_VERSION + 1)
    assert transit.flow_cache_key(cfg) != keys[0]
    assert transit.quiescent_cache_key(cfg) != keys[1]


@pytest.mark.parametrize("skin", [0.0, -0.3, math.nan, math.inf])
def test_skin_must_be_finite_and_positive(skin):
    with pytest.raises(ConfigError) as info:
        parse_config({"run": {"skin": skin}})
    assert "run.skin" in str(info.value)


@pytest.mark.parametrize("field, value", [("skin", 0.7), ("sort_every", 20), ("fields_every", 5)])
def test_the_list_fields_name_their_own_developed_flow_but_share_the_reference(
    monkeypatch, field, value
):
    """The list's fields change a trajectory's bits (its cell order), not its physics, and
    fields_every the developed flow's binned fields: a flow developed with other values is
    another cache entry, and the quiescent reference (no fields; made with the list's defaults
    whatever the run's) is one for both."""
    from mechanopore.protocols import transit

    base = {"channel": {"kind": "constriction"}, "capsule": {"enabled": True}}
    default, other = parse_config(base), parse_config(base | {"run": {field: value}})
    assert transit.flow_cache_key(default) != transit.flow_cache_key(other)
    # the defaults named explicitly keep the names of before
    named = parse_config(base | {"run": {field: getattr(default.run, field)}})
    assert transit.flow_cache_key(named) == transit.flow_cache_key(default)
    assert transit.quiescent_cache_key(other) == transit.quiescent_cache_key(default)
    seen = []

    class Made(Exception):
        pass

    def capture(model, *args, **kwargs):
        seen.append(model)
        raise Made

    monkeypatch.setattr(transit, "make_engine", capture)
    with pytest.raises(Made):
        transit._quiescent(other, 1)
    assert seen[0]["skin"] == default.run.skin
    assert seen[0]["sort_every"] == default.run.sort_every


def test_the_stored_hashes_do_not_move_when_a_neutral_field_is_added():
    """Finished rows and caches are found by hashes of the configuration. A field added with a
    default that reproduces the bits of before (config.HASH_NEUTRAL) must not move them, or every
    study and sweep folder would refuse its finished runs and every cache would be recomputed.
    Pinned: the W = 12 transit's keys as they were before `integrator.pair_precision` existed,
    when every run was double (they move, rightly, with TRAJECTORY_VERSION or with any change of
    the physics). Since the default became mixed, a run that names "double" keeps them."""
    from mechanopore import _core
    from mechanopore.protocols.transit import flow_cache_key, quiescent_cache_key
    from mechanopore.studies.rows import config_hash

    data = {
        "channel": {"kind": "constriction", "constriction_width": 12.0},
        "integrator": {"pair_precision": "double"},
    }
    cfg = parse_config(data | {"capsule": {"enabled": True}})
    keys = (
        flow_cache_key(cfg),
        quiescent_cache_key(cfg),
        config_hash(cfg.model_dump(mode="json", by_alias=True)),
    )
    if _core.TRAJECTORY_VERSION == 3:
        assert keys == ("741075fa286928c9", "288b7b23890d0310", "d3072aa46c4aaeae")
    # a value that is not the neutral one is hashed
    mixed = parse_config(data | {"capsule": {"enabled": True}, "integrator": {}})
    assert mixed.integrator.pair_precision == "mixed"
    assert flow_cache_key(mixed) != keys[0] and quiescent_cache_key(mixed) != keys[1]
    assert config_hash(mixed.model_dump(mode="json", by_alias=True)) != keys[2]
