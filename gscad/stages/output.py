"""Stage ``report``: every output file of a design and the report that points to them."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from gscad.stages.results import ReportResult

if TYPE_CHECKING:  # pragma: no cover
    from gscad.pipeline import Design

__all__ = ["report"]


def report(design: "Design", out: str | Path) -> ReportResult:
    """Write the files of every stage that has run (gscad.pipeline_outputs) and the report into ``out``."""
    from gscad.pipeline_outputs import write_outputs

    return ReportResult(write_outputs(design, Path(out)))
