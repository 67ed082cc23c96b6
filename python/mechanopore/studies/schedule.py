"""The order a study hands its runs to the workers: the longest first, so that the workers
finish together, and a run that shares another's developed flow not at the same time as it.

A study's runs take from one to five minutes of one worker each (the paper study, 2026-12-24:
W = 8 transits 240 s, W = 16 ones 60 s). Handed out in the study's own order (seed by seed)
one worker idled for the last minute. Ordered longest first (the LPT rule of scheduling
theory, within 4/3 of the best makespan) they come within a few seconds of the even split.

The cost of a run is estimated from its configuration alone, in particle-steps:

* **transit**: the capsule rides with the mean flow through the channel's local cross-section
  h(x), so it takes ∫ h dx / Q from its start to ``protocol.target_x``, where Q is the
  lubrication flux of the body-force-driven periodic channel, Q = f L / (12 ν ∫ h⁻³ dx) (a
  pressure gradient that averages to zero over the period balances f against the local
  Poiseuille resistances h³ / 12ν). ν is the apparent viscosity measured in the straight
  channel, η = 9.6 at ρ = 3 (physics.md §8.3); the fluid thins under shear, so this is a
  scale, not a prediction. Measured against the paper study's transits (W = 8, 12, 16 and the
  straight channel at f = 0.04): 200 000 / 84 000 / 50 000 / 27 600 steps estimated,
  226 000 / 90 900 / 51 740 / 30 780 run (``tests/unit/test_schedule.py``).
* **flow development**, counted for the one run that develops a flow the others reuse
  (``protocols.transit.flow_cache_key``), and for none when the cache holds it already: the
  mean of the fewest and most windows, in the segment of 1 / ``develop_tiles`` of the channel
  (plus one confirming window of the whole channel when tiled, ``develop_confirm_window``
  steps).

Only the order changes, never a run: every run is the same whichever worker runs it when.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mechanopore import geometry
from mechanopore.config import RunConfig

__all__ = ["ETA_APPARENT", "expected_cost", "longest_first", "transit_steps"]

#: The apparent viscosity of the paper fluid in the straight channel (physics.md §8.3).
ETA_APPARENT = 9.6


def transit_steps(cfg: RunConfig, bins: int = 3000) -> float:
    """The steps the capsule takes from its start to ``protocol.target_x`` riding with the
    lubrication estimate of the mean flow (module docs), at most ``protocol.max_transit_steps``
    (which it is for a channel without two walls or without a body force)."""
    p, length = cfg.protocol, float(cfg.channel.length)
    xs = (np.arange(bins) + 0.5) * (length / bins)
    h = geometry.gap_between_walls(cfg.channel.to_geometry(), xs)
    force = float(cfg.flow.body_force)
    if h is None or not np.all(h > 0) or not force > 0:
        return float(p.max_transit_steps)
    dx = length / bins
    nu = ETA_APPARENT / cfg.system.density
    flux = force * length / (12.0 * nu * float(np.sum(h**-3.0)) * dx)
    x0 = float(cfg.capsule.centres[0][0]) if cfg.capsule.centres else 0.0
    # the path may run past the channel's end into its periodic continuation
    along = (np.arange(bins * 2) + 0.5) * dx
    h2 = np.concatenate([h, h])
    area = float(np.sum(h2[(along >= x0) & (along < p.target_x)])) * dx
    return min(area / flux / cfg.integrator.dt, float(p.max_transit_steps))


def expected_cost(cfg: RunConfig, *, develops: bool) -> float:
    """The particle-steps a transit run of ``cfg`` is expected to take (module docs);
    ``develops``: it develops its flow (no other run has, or will have, by the time it
    needs it)."""
    ch = cfg.channel.to_geometry()
    n = cfg.system.density * geometry.fluid_area(ch)
    cost = n * transit_steps(cfg)
    if develops:
        p = cfg.protocol
        windows = 0.5 * (p.develop_min_windows + p.develop_max_windows)
        cost += n * p.develop_window * windows / p.develop_tiles
        if p.develop_tiles > 1:
            cost += n * p.confirming_window
    return cost


def longest_first(costs: Sequence[float], waits_for: Sequence[int | None], jobs: int) -> list[int]:
    """The order (indices) in which to hand items of ``costs`` to ``jobs`` workers: the most
    expensive first, except that item k with ``waits_for[k]`` = j (j develops the flow k
    reuses) goes no sooner than ``jobs`` places after j, so that it does not wait for j on a
    worker of its own. Ties keep the given order; when nothing left may go, the most expensive
    does."""
    if len(waits_for) != len(costs):
        raise ValueError("costs and waits_for differ in length")
    left = sorted(range(len(costs)), key=lambda k: (-costs[k], k))
    placed: dict[int, int] = {}
    order: list[int] = []
    while left:
        pick = 0
        for n, k in enumerate(left):
            j = waits_for[k]
            if j is None or (j in placed and len(order) - placed[j] >= jobs):
                pick = n
                break
        k = left.pop(pick)
        placed[k] = len(order)
        order.append(k)
    return order
