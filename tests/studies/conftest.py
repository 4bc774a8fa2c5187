"""Fixtures shared by the end-to-end study tests."""

import shutil
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from hristudy.core.cli import main

STUDIES = Path(__file__).resolve().parents[2] / "studies"


@pytest.fixture
def run_study() -> Callable[..., pd.DataFrame]:
    """``run_study(study, out, *extra)``: ``hristudy run`` on 2 workers, then its episodes.csv.

    The run must exit 0 with no failed session.
    """

    def run(study: Path, out: Path, *extra: str) -> pd.DataFrame:
        args = ["run", str(study), "--out", str(out), "--no-progress", "--workers", "2", *extra]
        assert main(args) == 0
        assert "Failed sessions" not in (out / "summary.txt").read_text()
        return pd.read_csv(out / "episodes.csv", keep_default_na=False)

    return run


@pytest.fixture
def legible_artifacts(tmp_path: Path) -> Path:
    """``tmp_path`` holding the shipped ``studies/legible_*.npz`` models a reduced study names."""
    for npz in STUDIES.glob("legible_*.npz"):
        shutil.copy(npz, tmp_path / npz.name)
    return tmp_path
