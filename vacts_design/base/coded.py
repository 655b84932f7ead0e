"""Text columns as integer codes into their labels (results tables without a string per row)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["Coded"]


@dataclass(frozen=True)
class Coded:
    """A text column as integer codes into its labels: ``labels[codes]``.

    What :meth:`BatchResult.columns` gives for text columns with ``coded=True`` (the study
    runner stores them as Parquet dictionary columns without building a string per row).
    """

    codes: NDArray[np.intp]
    labels: NDArray[np.object_]

    def __len__(self) -> int:
        return len(self.codes)

    def __array__(self, dtype=None, copy=None) -> NDArray:
        out = np.asarray(self.labels, dtype=object)[self.codes]
        return out if dtype is None else out.astype(dtype)
