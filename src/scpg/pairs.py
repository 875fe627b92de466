"""The compiled half of :func:`scpg.instantiation.split_pairs` (imported on first use, so that the
instantiation layer, and every backend's checks, load without numba; :func:`scpg.jit.compiled` gives
its ahead-of-time build where there is one)."""

from __future__ import annotations

import numpy as np

from scpg.jit import numba


@numba.njit(cache=True, nogil=True)
def split_pairs_compiled(flat, n_post):
    pre = np.empty(flat.shape[0], np.int32)
    post = np.empty(flat.shape[0], np.int32)
    for i in range(flat.shape[0]):
        q = flat[i] // n_post
        pre[i] = q
        post[i] = flat[i] - q * n_post
    return pre, post

