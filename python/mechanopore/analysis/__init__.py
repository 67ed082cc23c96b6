"""Analysis of saved runs (works on files, so old runs can be re-analysed)."""

from mechanopore.analysis.fields import field_means, load_fields

__all__ = ["field_means", "load_fields"]
