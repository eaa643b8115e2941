"""The progress bar of the table bakes: :class:`brdfgen.progress.Progress` (on tqdm).

Kept as an import path for the callers of ``brdfgen.tables.progress.Progress``; the bar is
shared by all long work and lives in :mod:`brdfgen.progress`.
"""

from ..progress import Progress, format_count, format_duration

__all__ = ["Progress", "format_duration", "format_count"]
