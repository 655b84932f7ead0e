"""Fixtures shared by every test folder."""

from __future__ import annotations

import os
import shutil
from typing import Any

import pytest
from hypothesis import settings

from tests.support import shipped_config

# No per-example deadline anywhere: CI machines are shared and their speed drifts, and a
# property that holds is not made false by a slow example (tests that set their own
# settings keep them; this is the default they start from).
settings.register_profile("vacts", deadline=None)
settings.load_profile("vacts")


@pytest.fixture
def vacts_table2() -> dict[str, Any]:
    """The Table II VACTS (``configs/vacts_table2.yaml``), validated."""
    return shipped_config("vacts_table2.yaml")


@pytest.fixture
def acts_table2() -> dict[str, Any]:
    """Its ACTS twin (``configs/acts_table2.yaml``), validated."""
    return shipped_config("acts_table2.yaml")


@pytest.fixture
def prototype() -> dict[str, Any]:
    """The 670 g prototype of Sec. V (``configs/prototype.yaml``), validated."""
    return shipped_config("prototype.yaml")


@pytest.fixture
def chromium() -> str:
    """Debian's chromium: skipped locally when absent, a failure in CI (.ci/run installs it)."""
    path = shutil.which("chromium")
    if path is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (CI is set: .ci/run installs it)")
        pytest.skip("chromium is not installed (apt-get install chromium)")
    return path
