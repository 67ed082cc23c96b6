"""Input/output: atomic files, GSD trajectories, checkpoints, tables and provenance."""

from mechanopore.io.atomic import atomic_write_bytes, atomic_write_text, write_json
from mechanopore.io.provenance import provenance

__all__ = ["atomic_write_bytes", "atomic_write_text", "write_json", "provenance"]
