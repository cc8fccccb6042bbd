"""Array copies inside numba kernels, as element loops.

numba compiles an array-to-slice assignment (``x[:] = y``) with its shape-mismatch error,
whose message formatting (str of tuples, join) costs 3.5 to 4.5 s of cold compile per
process and tuple length; these loops compile in milliseconds. A test
(tests/verlet/test_copies.py) keeps the kernels free of such assignments.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, error_model="numpy")
def copy_rows(dst: np.ndarray, src: np.ndarray) -> None:
    """dst[p, q] = src[p, q] for every element; both shape (n, d), equal shapes."""
    for p in range(dst.shape[0]):
        for q in range(dst.shape[1]):
            dst[p, q] = src[p, q]
