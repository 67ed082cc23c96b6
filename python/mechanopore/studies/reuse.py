"""Reuse of finished runs whose configuration is identical (a study's runs inside a sweep, say).

A run is deterministic: the same resolved configuration and seed give bitwise the same
trajectory on any number of threads and after any restart (the engine's guarantee, tested in
``tests/unit`` and the checksums of ``bench/RESULTS.md``). So a run of a sweep whose resolved
configuration equals that of a *complete* run folder elsewhere — every field, the seed included,
except ``run.threads`` — would only recompute that folder. :func:`reuse_runs` copies such
folders instead, and :func:`reuse_caches` copies the developed flows and quiescent references
(whose file names are hashes of the configuration they were made from) into the sweep's cache.

A reusable folder is one the transit runner wrote: a ``config.toml`` (the resolved
configuration), a ``summary.json`` with ``"status": "complete"``, and this engine's trajectory
version (``engine.json``: the same configuration means nothing across engines that give
different bits). The developed flows' and references' cache names include that version too.
Each copy is made in a temporary folder and renamed into place, so an interruption never leaves
half a copy, and it records where it came from in ``reused_from.json``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from mechanopore.config import ConfigError, RunConfig, load_config, parse_config, run_identity
from mechanopore.io.provenance import engine_mismatch

CACHE_PATTERNS = ("flow_*.npz", "quiescent_*.npz")
# the cache's own names: <what>_<16 hex digits of the configuration hash>.npz (a run folder's
# flow_fields.npz is not one)
CACHE_NAME = re.compile(r"^(flow|quiescent)_[0-9a-f]{16}\.npz$")


def index_complete_runs(folders: Iterable[str | os.PathLike]) -> dict[str, Path]:
    """Complete run folders under ``folders`` (searched recursively), by
    :func:`mechanopore.config.run_identity`.

    Where two folders hold the same configuration the first found (sorted paths) is kept.
    Folders that are not complete, whose ``config.toml`` no longer parses, or that hold another
    engine trajectory version (their ``engine.json``; :mod:`mechanopore.io.provenance`), are
    skipped.
    """
    found: dict[str, Path] = {}
    for root in folders:
        root = Path(root).expanduser()
        if not root.is_dir():
            raise FileNotFoundError(f"reuse: {root} is not a folder")
        for summary in sorted(root.rglob("summary.json")):
            folder = summary.parent
            cfg_path = folder / "config.toml"
            if not cfg_path.is_file():
                continue
            try:
                status = json.loads(summary.read_text()).get("status")
            except (OSError, ValueError, AttributeError):
                continue
            if status != "complete":
                continue
            if engine_mismatch(folder):
                continue  # another engine's trajectory: not this run
            try:
                cfg = load_config(cfg_path)
            except (ConfigError, OSError, ValueError):
                continue
            found.setdefault(run_identity(cfg), folder.resolve())
    return found


def copy_run(source: Path, dest: Path) -> None:
    """Copies the run folder ``source`` to ``dest`` atomically (replacing an unfinished
    ``dest``) and writes ``dest/reused_from.json``."""
    dest = Path(dest)
    tmp = dest.with_name(f".{dest.name}.reuse-tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(source, tmp)
    (tmp / "reused_from.json").write_text(
        json.dumps({"source": str(source), "copied_at": time.time()}, indent=2)
    )
    if dest.exists():
        shutil.rmtree(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    os.replace(tmp, dest)


def reuse_runs(
    tasks: Iterable[tuple[str, RunConfig | Mapping[str, Any], str | os.PathLike]],
    folders: Iterable[str | os.PathLike],
) -> dict[str, Path]:
    """For each ``(run_id, resolved config dict, run folder)`` whose configuration equals a
    complete run under ``folders``, copies that run into the run folder.

    Returns ``{run_id: source folder}`` of the runs copied.
    """
    index = index_complete_runs(folders)
    copied: dict[str, Path] = {}
    if not index:
        return copied
    for run_id, config, folder in tasks:
        try:
            key = run_identity(config if isinstance(config, RunConfig) else parse_config(config))
        except ConfigError:
            continue
        src = index.get(key)
        dest = Path(folder).expanduser().resolve()
        if src is None or src == dest:
            continue
        copy_run(src, dest)
        copied[run_id] = src
    return copied


def reuse_caches(folders: Iterable[str | os.PathLike], cache: str | os.PathLike) -> list[str]:
    """Copies developed flows and quiescent references found under ``folders`` into ``cache``
    (those not there yet). Their names are hashes of what they were made from, so a file is
    used only by runs that would have made exactly it. Returns the names copied."""
    cache = Path(cache)
    names: list[str] = []
    for root in folders:
        for pattern in CACHE_PATTERNS:
            for f in sorted(Path(root).expanduser().rglob(pattern)):
                target = cache / f.name
                if (
                    not CACHE_NAME.match(f.name)
                    or target.exists()
                    or f.parent.resolve() == cache.resolve()
                ):
                    continue
                cache.mkdir(parents=True, exist_ok=True)
                tmp = cache / f".{f.name}.reuse-tmp"
                shutil.copy2(f, tmp)
                os.replace(tmp, target)
                names.append(f.name)
    return names
