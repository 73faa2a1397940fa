"""The run record: the history, result and design of a run committed together per iteration, the
run directory (its name, its lock, killed or running), loading a run back (its problem and points),
and the comparison table of runs.

May import model/, plan/, problem/ and solve/; never export/, replay/, view/ or cli/."""

from comorph.record.run_record import RunRecorder, load_history, load_run, point_summary
from comorph.record.table import comparison_table

__all__ = ["RunRecorder", "comparison_table", "load_history", "load_run", "point_summary"]
