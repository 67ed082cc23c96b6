"""Provenance for the report: the report generator's versions and the runs' [C] decisions.

The [C] decisions are the configuration fields whose description in
:class:`mechanopore.config.RunConfig` starts with "[C]" (a choice made where the paper is
silent, physics.md §7); each run's resolved config (``summary.json["config"]``) is walked
alongside the pydantic schema to report their values.  A run may also carry its own
``summary["decisions"]`` (list or mapping), which is reported as given.
"""

from __future__ import annotations

import platform
import types
import typing
from collections.abc import Mapping
from importlib import metadata
from typing import Any

__all__ = ["c_decisions", "report_provenance"]

_MISSING = object()


def _version(dist: str) -> str:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return "not installed"


def report_provenance() -> dict[str, Any]:
    """Versions of the report generator's stack and the git commit of the source tree."""
    try:
        from mechanopore.io.provenance import git_commit

        commit = git_commit()
    except Exception:  # the report must not fail on provenance
        commit = "unknown"
    out = {
        "git_commit": commit,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }
    for dist in (
        "mechanopore",
        "numpy",
        "scipy",
        "matplotlib",
        "pandas",
        "imageio",
        "imageio-ffmpeg",
        "pillow",
    ):
        out[dist] = _version(dist)
    return out


def _submodel(annotation: Any):
    from pydantic import BaseModel

    origin = typing.get_origin(annotation)
    if origin is not None and origin not in (typing.Union, types.UnionType):
        return None  # list[...] / dict[...] of models are values, not sections
    cands = [annotation, *typing.get_args(annotation)]
    for c in cands:
        if isinstance(c, type) and issubclass(c, BaseModel):
            return c
    return None


def _walk(model, data: Any, prefix: str, rows: list[dict[str, Any]]) -> None:
    for name, f in model.model_fields.items():
        key = f.alias or name
        val = _MISSING
        if isinstance(data, Mapping):
            val = data.get(key, data.get(name, _MISSING))
        sub = _submodel(f.annotation)
        if sub is not None:
            _walk(sub, val if isinstance(val, Mapping) else {}, f"{prefix}{key}.", rows)
            continue
        desc = (f.description or "").strip()
        if desc.startswith("[C]"):
            present = val is not _MISSING
            rows.append(
                {
                    "field": f"{prefix}{key}",
                    "value": val if present else f.get_default(call_default_factory=True),
                    "source": "run config" if present else "default (not in the run's config)",
                    "description": desc[3:].strip(),
                }
            )


def c_decisions(config: Mapping[str, Any] | None) -> list[dict[str, Any]]:
    """The [C] fields of a run's resolved config: rows with field, value, source, description.

    Fields absent from ``config`` are listed with the schema default (source says so); an empty
    list when the schema cannot be imported or ``config`` is not a mapping.
    """
    if not isinstance(config, Mapping):
        return []
    try:
        from mechanopore.config import RunConfig
    except Exception:  # another engineer may be mid-edit; the report goes on
        return []
    rows: list[dict[str, Any]] = []
    try:
        _walk(RunConfig, config, "", rows)
    except Exception:
        return rows
    return rows
