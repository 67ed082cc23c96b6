"""The row store of a folder of runs, shared by sweeps and the paper study.

Each finished run (complete, incomplete, failed or interrupted) leaves one row,
``OUT/rows/<run_id>.json``, written atomically as soon as the executor returns it;
``OUT/results.csv`` gathers the rows in run order
(:data:`~mechanopore.io.results.META_COLUMNS`, the parameter columns after ``run_id``, the
metric columns at the end). The rows are what a folder's resume
reads: a run is done when its row says ``complete``, its configuration hash is the one asked
for and its engine's trajectory version is this engine's. A folder whose complete rows were
made from another configuration or by another engine version is refused (:class:`StoreError`),
so one table never mixes two models or two engines.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from mechanopore.config import hash_view
from mechanopore.io.atomic import atomic_write_text, write_json
from mechanopore.io.provenance import UNSTAMPED_VERSION, trajectory_version
from mechanopore.io.results import META_COLUMNS

__all__ = ["RowSpec", "RowStore", "StoreError", "config_hash", "read_rows"]


class StoreError(RuntimeError):
    """A folder's rows cannot be resumed by these runs (the message says why)."""


def config_hash(data: Mapping[str, Any]) -> str:
    """Hash of a run's physics: its resolved configuration (``model_dump(mode="json",
    by_alias=True)``) without ``run.threads`` and ``run.seed`` (the seed is a column of its own),
    as :func:`mechanopore.config.hash_view` sees it."""
    data = hash_view(json.loads(json.dumps(dict(data))))
    data.get("run", {}).pop("threads", None)
    data.get("run", {}).pop("seed", None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class RowSpec:
    """What the store knows of one run before it runs: its name, the index of its parameter
    point, the point's values (the parameter columns), its seed and its configuration hash."""

    run_id: str
    point: int
    params: Mapping[str, Any]
    seed: int
    config_hash: str


def read_rows(out_dir: str | os.PathLike) -> list[dict[str, Any]]:
    """Every row file under ``out_dir/rows`` (unreadable files skipped)."""
    rows = []
    for path in sorted((Path(out_dir) / "rows").glob("*.json")):
        try:
            rows.append(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, json.JSONDecodeError):
            continue
    return rows


def _csv_value(value: Any) -> Any:
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return value


class RowStore:
    """The rows of one folder of runs (``specs`` in run order; ``parameters``: the parameter
    columns; ``outputs``: the metric columns to keep, None for every metric a row has).

    Raises:
        StoreError: the folder holds complete rows of another configuration or engine version.
    """

    def __init__(
        self,
        out: Path,
        specs: Sequence[RowSpec],
        parameters: Sequence[str],
        outputs: Sequence[str] | None = None,
    ) -> None:
        self.out = Path(out)
        self.rows_dir = self.out / "rows"
        self.specs = {s.run_id: s for s in specs}
        self.parameters = list(parameters)
        self.outputs = list(outputs) if outputs else None
        self.version = trajectory_version()
        self.rows: dict[str, dict[str, Any]] = {}
        #: rows in the folder that belong to none of these runs (left out of the table)
        self.foreign = 0
        for row in read_rows(self.out):
            if row.get("run_id") in self.specs:
                self.rows[row["run_id"]] = row
            else:
                self.foreign += 1
        self._refuse_mixed()

    def _refuse_mixed(self) -> None:
        done = {rid: row for rid, row in self.rows.items() if row.get("status") == "complete"}
        stale = [rid for rid, row in done.items() if row.get("config_hash") != self._hash(rid)]
        if stale:
            listed = ", ".join(stale[:5]) + (" ..." if len(stale) > 5 else "")
            raise StoreError(
                f"{self.out} holds finished runs of a different configuration ({len(stale)}: "
                f"{listed}): the configuration or the code defaults changed since they ran. "
                "Use a new output folder, or delete those runs' folders and rows/ files."
            )
        # rows written before they carried the version hold version 1 (io.provenance)
        other = sorted(
            {row.get("trajectory_version", UNSTAMPED_VERSION) for row in done.values()}
            - {self.version}
        )
        if other:
            raise StoreError(
                f"{self.out} holds finished runs of engine trajectory version(s) {other}; this "
                f"engine's is {self.version}, and mixing them in one table would mix two "
                "engines. Use a new output folder (add --reuse to copy what still matches)."
            )

    def _hash(self, run_id: str) -> str:
        return self.specs[run_id].config_hash

    def status(self, run_id: str) -> str | None:
        """The status of a run's row (None: no row yet)."""
        row = self.rows.get(run_id)
        return None if row is None else row.get("status")

    def is_complete(self, run_id: str) -> bool:
        return self.status(run_id) == "complete"

    def record(self, run_id: str, outcome: Mapping[str, Any]) -> dict[str, Any]:
        """Writes the row of a run the executor returned (``outcome``: its status, error,
        wall time, host, finish time and metrics) and rewrites ``results.csv``."""
        spec = self.specs[run_id]
        row = {
            "point": spec.point,
            "run_id": run_id,
            "params": dict(spec.params),
            "seed": spec.seed,
            "status": outcome.get("status", "failed"),
            "error": outcome.get("error") or "",
            "wall_time_s": outcome.get("wall_time_s"),
            "host": outcome.get("host") or "",
            "finished_at": outcome.get("finished_at") or "",
            "config_hash": spec.config_hash,
            "trajectory_version": self.version,
            "metrics": self._metric_keys(outcome.get("metrics") or {}),
        }
        write_json(self.rows_dir / f"{run_id}.json", row)
        self.rows[run_id] = row
        self.write_csv()
        return row

    def forget(self, run_id: str) -> None:
        """Drops a run's row (its file too), so that the run counts as not run."""
        self.rows.pop(run_id, None)
        (self.rows_dir / f"{run_id}.json").unlink(missing_ok=True)
        self.write_csv()

    def _metric_keys(self, metrics: Mapping[str, Any]) -> dict[str, Any]:
        """Metric names that clash with a bookkeeping or parameter column get ``metric_``."""
        taken = set(META_COLUMNS) | set(self.parameters)
        return {(f"metric_{k}" if k in taken else k): v for k, v in metrics.items()}

    def metric_names(self) -> list[str]:
        if self.outputs:
            return list(self.outputs)
        names: list[str] = []
        for run_id in self.specs:
            for key in (self.rows.get(run_id) or {}).get("metrics", {}):
                if key not in names:
                    names.append(key)
        return names

    def table(self) -> pd.DataFrame:
        """The rows in run order, as ``results.csv`` holds them."""
        metrics = self.metric_names()
        records = []
        for run_id in self.specs:
            row = self.rows.get(run_id)
            if row is None:
                continue
            rec: dict[str, Any] = {"point": row["point"], "run_id": run_id}
            for p in self.parameters:
                rec[p] = _csv_value(row["params"].get(p))
            for key in META_COLUMNS[2:]:
                rec[key] = row.get(key)
            for m in metrics:
                rec[m] = row.get("metrics", {}).get(m)
            records.append(rec)
        columns = ["point", "run_id", *self.parameters, *META_COLUMNS[2:], *metrics]
        return pd.DataFrame.from_records(records, columns=columns)

    def write_csv(self) -> Path:
        path = self.out / "results.csv"
        atomic_write_text(path, self.table().to_csv(index=False))
        return path
