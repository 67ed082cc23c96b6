"""Near-wall density, uniform against Gaussian pair noise (issue 11 §4; docs/decisions.md).

Usage: ``python bench/nearwall_noise.py uniform|gaussian SEED`` (about 3 min for uniform noise,
7 for Gaussian, on one core); writes ``nearwall_NOISE_SEED.json`` in the current folder.

The paper's straight channel cut to 60 rc (x-periodic), f = 0.06, alpha = 1, rho = 3: 300 tau of
development, then 10 blocks of 50 tau; density in bins of 0.25 rc; the layer within 0.5 rc of
each wall and the bulk (the middle 10 rc), block means and their standard errors.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from mechanopore.config import parse_config
from mechanopore.engine import make_engine, soft_start
from mechanopore.simulation import initial_state

LENGTH, HEIGHT, BINS = 60.0, 40.0, 160


def main(noise: str, seed: int) -> dict:
    cfg = parse_config(
        {
            "channel": {"kind": "straight", "length": LENGTH, "height": HEIGHT},
            "flow": {"body_force": 0.06},
            "integrator": {"noise": noise},
            "run": {"seed": seed},
        }
    )
    e = make_engine(cfg.engine_model(seed), initial_state(cfg, seed))
    soft_start(e, cfg.integrator.dt, cfg.run.soft_start_dt_factor, cfg.run.soft_start_steps)
    e.set_body_force(0.06, 0.0)
    t0 = time.time()
    e.run(60000)  # 300 tau of development
    e.enable_fields(1, BINS, 10)
    blocks = []
    for _ in range(10):
        e.reset_fields()
        e.run(10000)
        f = e.fields()
        sums = np.asarray(f["sums"]).reshape(f["n_kinds"], 7, f["nx"], f["ny"])
        count = sums[:, 0].sum(axis=(0, 1)) / f["samples"]
        blocks.append(count / (LENGTH * HEIGHT / BINS))
    b = np.array(blocks)
    near = np.concatenate([b[:, :2], b[:, -2:]], axis=1).mean(axis=1)  # within 0.5 rc
    mid = b[:, 60:100].mean(axis=1)

    def se(v: np.ndarray) -> float:
        return float(v.std(ddof=1) / np.sqrt(len(v)))

    return {
        "noise": noise,
        "seed": seed,
        "near_wall": float(near.mean()),
        "near_wall_se": se(near),
        "bulk": float(mid.mean()),
        "bulk_se": se(mid),
        "profile": b.mean(axis=0).tolist(),
        "seconds": time.time() - t0,
        "n": int(e.n),
    }


if __name__ == "__main__":
    out = main(sys.argv[1], int(sys.argv[2]))
    with open(f"nearwall_{out['noise']}_{out['seed']}.json", "w") as fh:
        json.dump(out, fh)
    print(out["noise"], out["seed"], out["near_wall"], out["near_wall_se"], out["bulk"])
