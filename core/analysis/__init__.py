"""Statistics of a study: declared in the study file, computed from the tidy results table.

Every analysis is a pure function of the results table (one row per participant x condition x
trial) and, for time-series analyses, of a loader of the episodes' series files, so a stored run
can be re-analysed without simulating again. See ``docs/analysis.md``.
"""

from .plots import plots
from .render import format_table, to_markdown, to_records, to_rich
from .result import AnalysisError, AnalysisResult
from .run import default_descriptives, parse_analyses, run_analyses, run_analysis
from .spec import (
    AnalysisSpec,
    DescriptivesSpec,
    FractionInBandSpec,
    MixedModelSpec,
    PairedTSpec,
    PercentChangeSpec,
    PosthocSpec,
    RmAnovaSpec,
    WilcoxonSpec,
)

__all__ = [
    "AnalysisError",
    "AnalysisResult",
    "AnalysisSpec",
    "DescriptivesSpec",
    "FractionInBandSpec",
    "MixedModelSpec",
    "PairedTSpec",
    "PercentChangeSpec",
    "PosthocSpec",
    "RmAnovaSpec",
    "WilcoxonSpec",
    "default_descriptives",
    "format_table",
    "parse_analyses",
    "plots",
    "run_analyses",
    "run_analysis",
    "to_markdown",
    "to_records",
    "to_rich",
]
