"""One rich progress bar with elapsed time and an ETA, or nothing when disabled.

rich prints only the final state when the output is not a terminal, which keeps CI logs clean.
"""

from __future__ import annotations

from typing import Any


class ProgressBar:
    """``with ProgressBar(True, total, "[bold]FDPD[/]", "{task.completed:.0f}/{task.total:.0f}
    steps") as bar: bar.update(done)``. Extra ``fields`` are available to the templates as
    ``{task.fields[name]}``."""

    def __init__(
        self,
        enabled: bool,
        total: float,
        label: str,
        amount: str,
        completed: float = 0.0,
        **fields: Any,
    ):
        self.enabled = bool(enabled) and total > 0
        if self.enabled:
            from rich.progress import (
                BarColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.p = Progress(
                TextColumn(label),
                BarColumn(),
                TextColumn(amount),
                TimeElapsedColumn(),
                TextColumn("ETA"),
                TimeRemainingColumn(),
            )
            self.task = self.p.add_task("run", total=total, completed=completed, **fields)

    def __enter__(self) -> ProgressBar:
        if self.enabled:
            self.p.__enter__()
        return self

    def __exit__(self, *exc: Any) -> bool:
        if self.enabled:
            self.p.__exit__(*exc)
        return False

    def update(self, completed: float, **fields: Any) -> None:
        if self.enabled:
            self.p.update(self.task, completed=max(completed, 0.0), **fields)
