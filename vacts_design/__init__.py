"""vacts_design: wrench-capability design-space explorer for aerial cable towed systems.

Implements Li, Erskine, Caro, Chriette, "Design and Control of a Variable Aerial Cable
Towed System", IEEE RA-L 5(2), 2020: propeller space -> thrust space -> tension space ->
available wrench set and capacity margin, for ACTS and VACTS, batched over designs.

The public API is importable from here::

    from vacts_design import load_system, evaluate_batch, evaluate_point, run_study

The layers, from the top: ``cli`` → ``optimize`` | ``maneuver`` → ``study`` → ``report`` →
``validation`` → ``model`` → ``kernels`` | ``config`` → ``base`` (``docs/ARCHITECTURE.md``).
Names are imported on first use, so ``import vacts_design`` stays light.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .base.version import __version__

#: Public name → the module that defines it.
_API = {
    # errors
    "ComputationError": "base.errors",
    "ConfigError": "base.errors",
    "InfeasibleError": "base.errors",
    "RunError": "base.errors",
    "StudyError": "base.errors",
    "VactsError": "base.errors",
    # configuration
    "load_system": "config.loading",
    "validate_system": "config.schema",
    "override_system": "config.overrides",
    "load_yaml": "config.yamlio",
    "dump_yaml": "config.yamlio",
    # the model
    "build_system": "model.system",
    "SystemBatch": "model.system",
    "evaluate_batch": "model.pipeline",
    "evaluate_point": "model.pipeline",
    "BatchResult": "model.pipeline",
    "METRICS": "model.pipeline",
    # studies and reports
    "load_study": "study.spec",
    "Study": "study.spec",
    "run_study": "study.runner",
    "build_report": "report.html",
    "read_results": "report.html",
    # optimisation
    "load_optimization": "optimize.spec",
    "run_optimization": "optimize.run",
    # maneuvers (closed-loop simulation)
    "load_maneuver": "maneuver.spec",
    "simulate_study": "maneuver.run",
}

__all__ = [
    "METRICS",
    "BatchResult",
    "ComputationError",
    "ConfigError",
    "InfeasibleError",
    "RunError",
    "Study",
    "StudyError",
    "SystemBatch",
    "VactsError",
    "__version__",
    "build_report",
    "build_system",
    "dump_yaml",
    "evaluate_batch",
    "evaluate_point",
    "load_maneuver",
    "load_optimization",
    "load_study",
    "load_system",
    "load_yaml",
    "override_system",
    "read_results",
    "run_optimization",
    "run_study",
    "simulate_study",
    "validate_system",
]

if TYPE_CHECKING:
    from .base.errors import (
        ComputationError,
        ConfigError,
        InfeasibleError,
        RunError,
        StudyError,
        VactsError,
    )
    from .config.loading import load_system
    from .config.overrides import override_system
    from .config.schema import validate_system
    from .config.yamlio import dump_yaml, load_yaml
    from .maneuver.run import simulate_study
    from .maneuver.spec import load_maneuver
    from .model.pipeline import METRICS, BatchResult, evaluate_batch, evaluate_point
    from .model.system import SystemBatch, build_system
    from .optimize.run import run_optimization
    from .optimize.spec import load_optimization
    from .report.html import build_report, read_results
    from .study.runner import run_study
    from .study.spec import Study, load_study


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'vacts_design' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__
