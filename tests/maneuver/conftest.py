"""Fixtures of the maneuver tests: setups built directly from a system config (no study
file), so each test states the controller and trajectory it needs."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from tests.support import shipped_config
from vacts_design.config.overrides import override_system
from vacts_design.maneuver.simulate import Setup, build_setup
from vacts_design.maneuver.spec import DEFAULTS, initial_task
from vacts_design.maneuver.trajectory import Trajectory


def make_setup(
    system: dict,
    duration: float,
    controller: dict | None = None,
    segments: tuple = (),
    disturbances: dict | None = None,
    integrator: dict | None = None,
    settle: float = 0.0,
) -> Setup:
    """A Setup of ``system`` for ``duration`` s (after ``settle`` s of hovering) with the
    study defaults overridden."""
    c = {**DEFAULTS["controller"], **(controller or {})}
    d = {**DEFAULTS["disturbances"], **(disturbances or {})}
    i = {**DEFAULTS["integrator"], **(integrator or {})}
    traj = Trajectory.build(initial_task(system), segments)
    ticks = round(duration * c["rate"])
    return build_setup(system, traj, c, i, d, ticks, settle_ticks=round(settle * c["rate"]))


@pytest.fixture(scope="session")
def setup_of() -> Callable[..., Setup]:
    """``setup_of(system_or_overrides, duration, **kw)``: a Setup of the prototype (with
    ``--set`` style overrides) or of a given system dict."""

    def build(system: Any = (), duration: float = 1.0, **kw: Any) -> Setup:
        if not isinstance(system, dict):
            system = override_system(shipped_config("prototype.yaml"), list(system))
        return make_setup(system, duration, **kw)

    return build
