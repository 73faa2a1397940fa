"""Results: the run record written after every accepted iteration, and the comparison table."""

from comorph.results.record import RunRecorder, load_run, point_summary
from comorph.results.table import comparison_table

__all__ = ["RunRecorder", "comparison_table", "load_run", "point_summary"]
