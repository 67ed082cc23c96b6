"""The one progress display of a folder of runs (a sweep or the paper study).

One line: runs done of the total, how many are running and how many failed, a bar of the
work done, the elapsed time and an ETA. The bar counts each finished run by its weight and
each running run by its weight times the fraction its runner last wrote to
``<run folder>/progress.json`` (the transit protocol writes it; a runner that does not counts
0 until it returns), so the ETA moves while long runs are under way. The weights are the
runs' expected costs where the caller knows them (``studies/schedule.py``: the paper study's
runs take from one to five minutes each, so a bar of runs counted alike ran slow while the
long ones went first and then leapt), else one each. A run's weight may hold a development
part: while its ``progress.json`` says ``"stage": "develop"`` the fraction is of that part,
and after it (``"transit"``, or no stage) of the rest.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from mechanopore.io.progress import ProgressBar

__all__ = ["RunsProgress"]


class RunsProgress(ProgressBar):
    """``with RunsProgress(enabled, "sweep", out / "runs", run_ids, done) as bar:`` then
    ``bar.finished(run_id, status)``, ``bar.set_running(n)``, ``bar.log(message)`` and
    ``bar.refresh()`` (at most twice a second unless ``force``). ``done`` maps the runs that
    were finished before this call to their status; ``weights`` maps run ids to their share of
    the bar (the expected cost; a run it does not name, or a weight that is not a positive
    number, counts as the mean of the others, or one), and ``develop`` to the part of it that
    is the run's flow development (none where not named; at most the whole weight)."""

    def __init__(
        self,
        enabled: bool,
        title: str,
        runs_dir: Path,
        run_ids: Sequence[str],
        done: Mapping[str, str] | None = None,
        weights: Mapping[str, float] | None = None,
        develop: Mapping[str, float] | None = None,
    ) -> None:
        self.runs_dir = Path(runs_dir)
        self.run_ids = list(run_ids)
        self.status: dict[str, str] = dict(done or {})
        self.running = 0
        self._last = 0.0
        self.weights = _weights(self.run_ids, weights or {})
        self.develop = {
            r: min(max(float((develop or {}).get(r, 0.0)), 0.0), w) for r, w in self.weights.items()
        }
        super().__init__(
            enabled,
            sum(self.weights.values()),
            f"[bold]{title}[/] " + "{task.fields[info]}",
            "{task.percentage:>5.1f} %",
            completed=sum(self.weights[r] for r in self.status if r in self.weights),
            info=self._info(),
        )

    def __exit__(self, *exc: Any) -> bool:
        self.refresh(force=True)
        return super().__exit__(*exc)

    def _info(self) -> str:
        done = sum(1 for s in self.status.values() if s == "complete")
        failed = sum(1 for s in self.status.values() if s == "failed")
        return f"{done}/{len(self.run_ids)} done, running {self.running}, failed {failed}"

    def log(self, message: str) -> None:
        """One line above the bar (plain text: no markup)."""
        if self.enabled:
            self.p.console.print(message, markup=False, highlight=False)

    def finished(self, run_id: str, status: str) -> None:
        self.status[run_id] = status
        self.refresh(force=True)

    def set_running(self, n: int) -> None:
        if n != self.running:
            self.running = n
            self.refresh(force=True)
        else:
            self.refresh()

    def refresh(self, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if not force and now - self._last < 0.5:
            return
        self._last = now
        total = 0.0
        for run_id in self.run_ids:
            w = self.weights[run_id]
            if run_id in self.status:
                total += w
                continue
            try:
                info = json.loads((self.runs_dir / run_id / "progress.json").read_text())
                f = min(1.0, max(0.0, float(info["fraction"])))
                d = self.develop[run_id]
                total += d * f if info.get("stage") == "develop" else d + (w - d) * f
            except (OSError, ValueError, KeyError, TypeError, AttributeError):
                pass
        self.update(total, info=self._info())


def _weights(run_ids: Sequence[str], given: Mapping[str, float]) -> dict[str, float]:
    """Each run's share of the bar: its given weight where that is a positive finite number,
    else the mean of those (1 where there are none)."""
    ids = set(run_ids)
    good = {r: float(w) for r, w in given.items() if r in ids and math.isfinite(w) and float(w) > 0}
    fill = sum(good.values()) / len(good) if good else 1.0
    return {r: good.get(r, fill) for r in run_ids}
