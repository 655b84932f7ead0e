"""vacts_design: wrench-capability design-space explorer for aerial cable towed systems.

Implements Li, Erskine, Caro, Chriette, "Design and Control of a Variable Aerial Cable
Towed System", IEEE RA-L 5(2), 2020: propeller space -> thrust space -> tension space ->
available wrench set and capacity margin, for ACTS and VACTS, batched over designs.
"""

from __future__ import annotations

from .errors import (
    ComputationError,
    ConfigError,
    InfeasibleError,
    RunError,
    StudyError,
    VactsError,
)

__version__ = "0.1.0"

__all__ = [
    "ComputationError",
    "ConfigError",
    "InfeasibleError",
    "RunError",
    "StudyError",
    "VactsError",
    "__version__",
]
