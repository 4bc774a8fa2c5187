"""Shared fixtures: the toy study text and a run helper."""

from pathlib import Path

import pytest

from hristudy.core.registry import load_plugins

STUDIES = Path(__file__).resolve().parents[1] / "studies"


@pytest.fixture(scope="session")
def toy_text() -> str:
    return (STUDIES / "toy.toml").read_text()


@pytest.fixture(scope="session")
def plugins():
    return load_plugins()


@pytest.fixture
def write_study(tmp_path):
    def write(text: str, name: str = "study.toml") -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return write
