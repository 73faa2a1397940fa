"""Design studies: a study file (a base spec and what varies in it), its cases run on Dask each as a
full run directory, the study table (study.json, study.csv) with its Pareto front, and the HTML
study report.

May import every stage before it (spec to run.py); never cli/."""

from comorph.study.study_file import Study, load_study
from comorph.study.sweep import sweep

__all__ = ["Study", "load_study", "sweep"]
