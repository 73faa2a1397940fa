"""Baselines comorph is measured against, run in the same process on the same problems."""

from comorph.baselines.paper_pipeline import PaperOptions, PaperPipeline, PaperStep

__all__ = ["PaperOptions", "PaperPipeline", "PaperStep"]
