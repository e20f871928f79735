"""Type aliases shared across layers, and the one way shared arrays are made read-only. L0: numpy only."""
from __future__ import annotations

import os
from typing import Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, "os.PathLike[str]"]
Matrix = npt.NDArray[np.float64]
"""(4, 4) float64, column-vector form: ``M = T @ R @ S``, translation in ``M[:3, 3]``."""
Matrices = npt.NDArray[np.float64]
"""(n, 4, 4) float64 stack of column-form matrices."""


def read_only(a: np.ndarray) -> np.ndarray:
    """`a` itself, flagged read-only (cached or shared arrays go out this way); returns `a`."""
    a.flags.writeable = False
    return a
