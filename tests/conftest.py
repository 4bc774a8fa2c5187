"""Test configuration: slow end-to-end studies run only with HRISTUDY_SLOW=1."""

import os

import pytest


def pytest_collection_modifyitems(config, items):
    if os.environ.get("HRISTUDY_SLOW"):
        return
    skip = pytest.mark.skip(reason="full-size study: set HRISTUDY_SLOW=1 to run")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
