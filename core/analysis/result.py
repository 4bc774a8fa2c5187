"""The outcome of one analysis, and the error raised when an analysis cannot run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["AnalysisError", "AnalysisResult"]


class AnalysisError(ValueError):
    """An analysis cannot run on this table (unknown column, too few participants, ...)."""


@dataclass(frozen=True)
class AnalysisResult:
    """Tables, one-line readings and notes of one analysis.

    Attributes
    ----------
    spec : AnalysisSpec
        The analysis as declared.
    title : str
        Heading (the spec's title or a default).
    kind : str
        The spec's ``type``.
    tables : dict of str to pandas.DataFrame
        Named result tables; the first is the main one. A boolean column ``significant`` marks
        rows whose test is significant at ``spec.alpha``.
    apa : list of str
        One-line readings in APA style, e.g. ``F(2, 40) = 3.36, p = .045, eta_p^2 = .14``.
    notes : list of str
        What was dropped, corrected or assumed, e.g. incomplete participants.
    error : str or None
        Why the analysis failed (then ``tables`` and ``apa`` are empty).
    values : dict of str to float
        Headline numbers, keyed ``"row:column"`` for every row of the main table and
        ``"column"`` for its first row; the keys a study's ``reported`` values refer to.
    index : int or None
        Position of the analysis in the study file, when known.
    """

    spec: Any
    title: str
    kind: str
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    apa: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    error: str | None = None
    values: dict[str, float] = field(default_factory=dict)
    index: int | None = None

    @property
    def ok(self) -> bool:
        """True when the analysis ran."""
        return self.error is None

    def reported_comparison(self) -> pd.DataFrame:
        """The paper's reported values beside ours.

        Returns
        -------
        pandas.DataFrame
            Columns ``quantity``, ``paper``, ``ours`` (NaN where we have no such value); empty
            when the spec reports nothing.
        """
        reported: Mapping[str, float | str] | None = getattr(self.spec, "reported", None)
        rows = []
        for key, paper in (reported or {}).items():
            ours = self.values.get(key, np.nan)
            rows.append({"quantity": key, "paper": paper, "ours": ours})
        return pd.DataFrame(rows, columns=["quantity", "paper", "ours"])


def headline_values(table: pd.DataFrame, label_column: str) -> dict[str, float]:
    """Numbers of a main table keyed ``"row:column"`` (and ``"column"`` for the first row)."""
    values: dict[str, float] = {}
    numeric = [
        c
        for c in table.columns
        if c != label_column
        and pd.api.types.is_numeric_dtype(table[c])
        and not pd.api.types.is_bool_dtype(table[c])
    ]
    for i, (_, row) in enumerate(table.iterrows()):
        for c in numeric:
            v = float(row[c])
            values[f"{row[label_column]}:{c}"] = v
            if i == 0:
                values[c] = v
    return values
