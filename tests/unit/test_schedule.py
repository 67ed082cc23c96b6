"""The order a study hands its runs to the workers (``studies.schedule``): the lubrication
estimate of a transit's length against the paper study's measured transits, and the
longest-first order with its rule for runs that reuse another's developed flow."""

from __future__ import annotations

from pathlib import Path

import pytest

from mechanopore.config import parse_config
from mechanopore.studies.paper import _longest_first, study_runs
from mechanopore.studies.schedule import expected_cost, longest_first, transit_steps

#: Transit steps of the paper study's seed-1 runs (``make study`` from a fresh clone,
#: 2026-12-24, results.csv's ``transit_steps``).
MEASURED = {"W8_s1": 226000, "W12_s1": 90900, "W16_s1": 51740, "straight_f0.04_s1": 30780}

#: Worker seconds of each run of a later one (results.csv's ``wall_time_s``; 2026-12-24, tenth
#: session, with the f = 0.5 flow developed in at most three windows, on a slow host).
SECONDS = {
    "W8_s1": 392, "W12_s1": 232, "W16_s1": 185, "straight_f0.04_s1": 89,
    "straight_f0.06_s1": 69, "straight_f0.08_s1": 59, "straight_f0.2_s1": 66,
    "straight_f0.5_s1": 95, "W8_s2": 303, "W12_s2": 146, "W16_s2": 75, "W8_s3": 330,
    "W12_s3": 145, "W16_s3": 80,
}  # fmt: skip


def _cfg(name: str):
    return parse_config(next(r for r in study_runs() if r.name == name).config)


@pytest.mark.parametrize("name", list(MEASURED))
def test_the_lubrication_estimate_is_within_15_percent_of_the_measured_transits(name):
    est = transit_steps(_cfg(name))
    assert abs(est / MEASURED[name] - 1) < 0.15, (name, est)


def test_the_estimate_follows_the_flux():
    """Narrower is slower (the resistance ∫ h⁻³ dx), half the force twice as long; capped by
    the step limit, which is also the answer without a body force."""
    w8, w12, w16 = (transit_steps(_cfg(f"W{w}_s1")) for w in (8, 12, 16))
    assert w8 > w12 > w16
    data = next(r for r in study_runs() if r.name == "W12_s1").config
    half = parse_config(dict(data, flow=dict(data["flow"], body_force=0.03)))
    assert transit_steps(half) == pytest.approx(2 * w12, rel=1e-12)
    capped = dict(data, protocol=dict(data["protocol"], max_transit_steps=1000))
    assert transit_steps(parse_config(capped)) == 1000
    still = parse_config(dict(data, flow=dict(data["flow"], body_force=0.0)))
    assert transit_steps(still) == still.protocol.max_transit_steps


def test_a_development_counts_its_windows_and_a_tiled_one_its_confirmation():
    """An untiled development: the mean of the fewest and most windows of the channel; a
    tiled one: as many of the segment, plus the confirming window of the whole channel."""
    from mechanopore import geometry

    for name, tiles, confirm in (("W12_s1", 1, None), ("straight_f0.04_s1", 5, 4000)):
        cfg = _cfg(name)
        p = cfg.protocol
        assert (p.develop_tiles, p.develop_confirm_window) == (tiles, confirm)
        n = cfg.system.density * geometry.fluid_area(cfg.channel.to_geometry())
        windows = 0.5 * (p.develop_min_windows + p.develop_max_windows)
        extra = expected_cost(cfg, develops=True) - expected_cost(cfg, develops=False)
        want = n * (p.develop_window * windows / tiles + (confirm or 0))
        assert extra == pytest.approx(want, rel=1e-12), name


def test_longest_first_keeps_a_flows_reusers_a_round_behind_it():
    assert longest_first([1.0, 5.0, 3.0], [None] * 3, 2) == [1, 2, 0]
    # item 1 reuses item 0's flow: with two workers it goes two places after it
    assert longest_first([10.0, 9.0, 8.0, 1.0], [None, 0, None, None], 2) == [0, 2, 1, 3]
    assert longest_first([10.0, 9.0, 8.0, 1.0], [None, 0, None, None], 1) == [0, 1, 2, 3]
    # nothing else left: the most expensive waiting one goes
    assert longest_first([10.0, 9.0, 8.0], [None, 0, 0], 3) == [0, 1, 2]
    with pytest.raises(ValueError):
        longest_first([1.0], [], 1)


def _makespan(order: list[str], jobs: int) -> float:
    """Two workers taking the runs in ``order`` as they free up, with the measured times."""
    free = [0.0] * jobs
    for name in order:
        k = free.index(min(free))
        free[k] += SECONDS[name]
    return max(free)


def test_the_paper_study_in_this_order_ends_sooner():
    """With the measured worker times the study's runs end sooner on two workers than in the
    study's own order (1 147 s against 1 185 s, the even split 1 133 s, on a slow host; at the
    ninth session's times 1 347 against 1 364 s, split 1 344 s), within half the shortest
    run's time of the even split (the runs ending last are the short ones), and each seed's
    runs of a constriction come at least two places after the seed-1 run that develops its
    flow."""
    runs = study_runs()
    order = [r.name for r in _longest_first(runs, Path("/nonexistent"), 2)]
    assert sorted(order) == sorted(r.name for r in runs)
    assert _makespan(order, 2) < _makespan([r.name for r in runs], 2)
    assert _makespan(order, 2) < (sum(SECONDS.values()) + min(SECONDS.values())) / 2
    for w in ("W8", "W12", "W16"):
        first = order.index(f"{w}_s1")
        assert all(order.index(f"{w}_s{s}") >= first + 2 for s in (2, 3))


def test_a_cached_flow_has_no_developer(tmp_path):
    """With the W = 8 flow in the cache, no run develops it: its three seeds lead."""
    from mechanopore.protocols.transit import flow_cache_key

    runs = study_runs()
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / f"flow_{flow_cache_key(_cfg('W8_s1'))}.npz").touch()
    order = [r.name for r in _longest_first(runs, tmp_path, 2)]
    assert set(order[:3]) == {"W8_s1", "W8_s2", "W8_s3"}


def test_the_study_bar_weighs_each_run_by_the_schedule_cost(tmp_path):
    """The study's progress bar gets each run's expected cost: a W = 8 transit weighs more than
    a W = 16 one, the run that develops a flow more than the seeds that reuse it, and a flow
    already in the cache is not counted again."""
    from mechanopore.protocols.transit import flow_cache_key
    from mechanopore.studies.paper import _expected_costs

    runs = study_runs()
    costs = dict(zip([r.name for r in runs], _expected_costs(runs, tmp_path)[0], strict=True))
    assert all(c > 0 for c in costs.values())
    assert costs["W8_s2"] > costs["W12_s2"] > costs["W16_s2"]
    assert costs["W8_s1"] > costs["W8_s2"]
    (tmp_path / "cache").mkdir()
    (tmp_path / "cache" / f"flow_{flow_cache_key(_cfg('W8_s1'))}.npz").touch()
    again = dict(zip([r.name for r in runs], _expected_costs(runs, tmp_path)[0], strict=True))
    assert again["W8_s1"] == pytest.approx(again["W8_s2"], rel=0.02)


def test_the_sweep_bar_weighs_each_run_by_the_schedule_cost():
    """A sweep's bar weighs its runs likewise: narrower is costlier, and with the flow cache a
    point's first seed develops the flow its other seeds reuse (without it, every seed
    develops its own)."""
    from mechanopore.studies.sweep import _expected_costs, load_sweep

    sweep = load_sweep(Path(__file__).parents[2] / "examples" / "sweep_width.toml")
    costs = _expected_costs(sweep)
    assert set(costs) == {r.run_id for r in sweep.runs}
    by_point: dict[int, list[float]] = {}
    for r in sweep.runs:
        by_point.setdefault(r.point.index, []).append(costs[r.run_id])
    first = [v[0] for _, v in sorted(by_point.items())]
    assert first == sorted(first, reverse=True)  # the widths ascend
    for v in by_point.values():
        assert v[0] > v[1] == pytest.approx(v[-1])
    sweep.config.flow_cache = False
    alone = _expected_costs(sweep)
    assert all(alone[r.run_id] >= costs[r.run_id] for r in sweep.runs)
    assert alone[sweep.runs[1].run_id] > costs[sweep.runs[1].run_id]
