"""
The only crossing between our column-form numpy matrices and USD's row-form Gf. L3.

``Gf.Matrix4d`` maps row vectors (``p' = p · M``, translation in row 3); ours map
column vectors. One is the transpose of the other.
"""
from __future__ import annotations

import numpy as np

from .._types import Matrices, Matrix


def to_gf(m: Matrix):
    """
    Column-form (4, 4) matrix to ``Gf.Matrix4d``.

    Parameters
    ----------
    m : (4, 4) float
    """
    from pxr import Gf

    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"m must be (4, 4), got {m.shape}")
    return Gf.Matrix4d(m.T.tolist())


def from_gf(g) -> Matrix:
    """``Gf.Matrix4d`` (or anything array-like in USD row form) to a column-form (4, 4) float64."""
    return np.array(g, dtype=np.float64).T.copy()


def from_gf_array(arr) -> Matrices:
    """``Vt.Matrix4dArray`` (row form) to an (n, 4, 4) column-form float64 stack."""
    a = np.array(arr, dtype=np.float64).reshape(-1, 4, 4)
    return np.ascontiguousarray(a.transpose(0, 2, 1))
