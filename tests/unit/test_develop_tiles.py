"""A straight channel's flow developed in a tiled periodic segment (``protocol.develop_tiles``).

The flow of a straight channel does not depend on x, so its steady state can be reached in one
periodic segment and tiled along the channel; the whole channel then confirms it for at least one
window. These tests check the tiling itself, the configuration's refusals, the cache names and
that the tiled flow is the untiled one within statistical error.
"""

from __future__ import annotations

import numpy as np
import pytest

from mechanopore.config import ConfigError, parse_config
from mechanopore.engine import STATE_KEYS, make_engine, run_steps
from mechanopore.protocols import transit


def _straight(k: int, **protocol) -> dict:
    """A 40 x 10 straight channel at f = 0.3 (mean flow about 1.0), developed in windows of
    2000 steps to 1 %."""
    return {
        "channel": {"kind": "straight", "length": 40.0, "height": 10.0},
        "flow": {"body_force": 0.3},
        "protocol": {
            "develop_window": 2000,
            "develop_tolerance": 0.01,
            "develop_min_windows": 4,
            "develop_max_windows": 12,
            "develop_tiles": k,
        }
        | protocol,
        "run": {"soft_start_steps": 200, "threads": 1},
    }


def test_tile_state_places_k_copies_side_by_side_with_new_ids():
    rng = np.random.default_rng(3)
    n, length = 50, 12.0
    state = {
        "x": rng.uniform(0, length, n),
        "y": rng.uniform(0, 5, n),
        "vx": rng.normal(size=n),
        "vy": rng.normal(size=n),
        "spin": rng.normal(size=n),
        "id": rng.permutation(n).astype(np.uint32),
        "kind": np.zeros(n, dtype=np.uint8),
    }
    out = transit.tile_state(state, 3, length)
    assert all(len(v) == 3 * n for v in out.values())
    np.testing.assert_array_equal(out["id"], np.arange(3 * n))
    for j in range(3):
        part = slice(j * n, (j + 1) * n)
        np.testing.assert_allclose(out["x"][part], state["x"] + j * length, rtol=0, atol=1e-12)
        for key in ("y", "vx", "vy", "spin", "kind"):
            np.testing.assert_array_equal(out[key][part], state[key])
    assert out["x"].min() >= 0 and out["x"].max() < 3 * length
    assert all(v.flags["C_CONTIGUOUS"] for v in out.values())


def test_tiles_are_refused_where_the_flow_depends_on_x():
    with pytest.raises(ConfigError) as info:
        parse_config({"channel": {"kind": "constriction"}, "protocol": {"develop_tiles": 5}})
    assert "protocol.develop_tiles" in str(info.value) and "straight" in str(info.value)


def test_tiles_are_refused_when_the_segment_is_shorter_than_the_channel_is_high():
    with pytest.raises(ConfigError) as info:
        parse_config(_straight(5))  # 8 rc segments of a 10 rc high channel
    assert "protocol.develop_tiles" in str(info.value) and "at most 4" in str(info.value)


def test_tiles_name_their_own_cache_and_one_tile_keeps_the_old_names():
    one, three = parse_config(_straight(1)), parse_config(_straight(4))
    assert transit.flow_cache_key(one) != transit.flow_cache_key(three)
    # develop_tiles = 1 is hash-neutral: the same key as a configuration without the field
    data = _straight(1)
    del data["protocol"]["develop_tiles"]
    assert transit.flow_cache_key(parse_config(data)) == transit.flow_cache_key(one)


def test_a_confirming_window_needs_tiles_and_a_hundred_steps():
    with pytest.raises(ConfigError) as info:
        parse_config(_straight(1, develop_confirm_window=400))
    assert "protocol.develop_confirm_window" in str(info.value) and "develop_tiles" in str(
        info.value
    )
    with pytest.raises(ConfigError) as info:
        parse_config(_straight(4, develop_confirm_window=99))
    assert "develop_confirm_window" in str(info.value)
    # the segment a tiled development runs in has no tiles, so no confirming window either
    segment = transit.segment_config(parse_config(_straight(4, develop_confirm_window=400)))
    assert segment.protocol.develop_tiles == 1
    assert segment.protocol.develop_confirm_window is None


def test_a_confirming_window_names_its_own_cache_and_none_keeps_the_old_name():
    plain, short = (parse_config(_straight(4, develop_confirm_window=w)) for w in (None, 400))
    assert transit.flow_cache_key(plain) != transit.flow_cache_key(short)
    data = _straight(4)
    assert "develop_confirm_window" not in data["protocol"]
    assert transit.flow_cache_key(parse_config(data)) == transit.flow_cache_key(plain)


def _mean_flow(cfg, flow, steps: int = 30000, every: int = 100) -> float:
    """The mean flow velocity of a developed flow over ``steps`` more steps."""
    model = cfg.engine_model(cfg.protocol.develop_seed)
    e = make_engine(model, {k: flow[k] for k in STATE_KEYS}, step=flow["engine_step"])
    series = []
    for _ in range(steps // every):
        run_steps(e, every, "test")
        t = e.thermo()
        series.append(t["px"] / (cfg.system.mass * t["n"]))
    return float(np.mean(series))


def test_a_tiled_development_gives_the_untiled_flow_at_less_cost():
    """Developed in one periodic quarter (10 x 10) and tiled, the straight channel carries the
    same mean flow as when developed whole: within 3 % over the next 30 000 steps (10 000-step
    means of this 1200-particle channel scatter by about 1.5 %), and the same velocity profile
    across the channel in its last window (within 5 % of the centre-line velocity, bin by bin).
    Its windows are counted, its fields cover the whole channel and it costs fewer
    particle-steps."""
    cfgs = {k: parse_config(_straight(k)) for k in (1, 4)}
    flows = {k: transit._develop(cfg, 1) for k, cfg in cfgs.items()}
    _a_short_confirmation_keeps_the_flow(cfgs, flows)
    assert flows[1]["segment_windows"] == 0
    assert 4 <= flows[4]["segment_windows"] < len(flows[4]["flux_history"])
    assert flows[1]["steady"] and flows[4]["steady"]
    assert abs(len(flows[4]["x"]) - len(flows[1]["x"])) <= 4  # each quarter filled at the density
    assert flows[4]["particle_steps"] < flows[1]["particle_steps"]
    assert flows[4]["field_vx"].shape == flows[1]["field_vx"].shape
    m1, m4 = (_mean_flow(cfgs[k], flows[k]) for k in (1, 4))
    assert abs(m4 - m1) < 0.03 * m1, (m1, m4)
    p1, p4 = (np.nanmean(flows[k]["field_vx"][0], axis=0) for k in (1, 4))  # profiles in y
    np.testing.assert_allclose(p4, p1, rtol=0, atol=0.05 * p1.max())


def test_the_paper_study_tiles_its_straight_runs_and_the_fastest_in_halves():
    """The paper study's straight flows develop in fifths, the never-steady f = 0.5 one in
    halves (in a fifth it blows up, docs/decisions.md) and in at most three windows (its
    limit cycle never meets the criterion), the constrictions' whole; every segment is at
    least as long as the channel is high, and every tiled flow is confirmed in a fifth of a
    window."""
    from mechanopore.studies.paper import (
        CONFIRM_PARTS,
        FAST_FORCE,
        FAST_TILES,
        FAST_WINDOWS,
        TILES,
        study_runs,
    )

    for quick in (False, True):
        most = 3 if quick else 6  # the study's develop_max_windows
        for r in study_runs(quick=quick, seeds=1):
            cfg = parse_config(r.config)
            k = cfg.protocol.develop_tiles
            force = cfg.flow.body_force
            confirm = cfg.protocol.develop_confirm_window
            fast = r.series == "straight" and force >= FAST_FORCE
            windows = min(most, FAST_WINDOWS) if fast else most
            assert cfg.protocol.develop_max_windows == windows, r.name
            assert cfg.protocol.develop_min_windows <= windows, r.name
            if r.series == "constriction":
                assert k == 1 and confirm is None, r.name
            else:
                assert k == (FAST_TILES if force >= FAST_FORCE else TILES), r.name
                assert cfg.channel.length / k >= cfg.channel.height, r.name
                # a fifth of the window confirms the tiled flow in the whole channel
                assert confirm == cfg.protocol.develop_window // CONFIRM_PARTS, r.name
    fast = [r for r in study_runs(seeds=1) if r.params["body_force"] >= FAST_FORCE]
    assert [r.name for r in fast if r.series == "straight"] == ["straight_f0.5_s1"]


def _a_short_confirmation_keeps_the_flow(cfgs, flows) -> None:
    """The same tiled development with a confirming window of 400 steps instead of 2000: the
    same segment windows bit for bit (the segment does not see the field), one confirming
    window judged, 1600 steps of the whole channel fewer, its fields binned over those 400
    steps, and the same mean flow within 3 % of the untiled one (as in the caller)."""
    short_cfg = parse_config(_straight(4, develop_confirm_window=400))
    short, tiled = transit._develop(short_cfg, 1), flows[4]
    k = tiled["segment_windows"]
    assert short["segment_windows"] == k
    np.testing.assert_array_equal(short["flux_history"][:k], tiled["flux_history"][:k])
    assert short["steady"] and len(short["flux_history"]) == k + 1 == len(tiled["flux_history"])
    n = len(short["x"])
    assert tiled["particle_steps"] - short["particle_steps"] == n * 1600
    assert short["engine_step"] == tiled["engine_step"] - 1600
    assert short["field_samples"] == 400 // short_cfg.run.fields_every
    m1, m4 = (_mean_flow(c, f) for c, f in ((cfgs[1], flows[1]), (short_cfg, short)))
    assert abs(m4 - m1) < 0.03 * m1, (m1, m4)
