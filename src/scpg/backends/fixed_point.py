"""What the integer engines (SpiNNaker's and Loihi's) share: the order in which a tick's spikes are sent.

Both engines replay the shared draws tick by tick: after the neurons of tick ``t`` have been
updated, the cells that fired, then the Poisson sources that fired in that tick, send their
weights. :func:`tick_sender` gives the presynaptic index (lowered numbering) of the ``k``-th
candidate of the tick, or -1 for a cell that did not fire; loop ``k`` over
``n_cells + (src_ptr[t + 1] - src_ptr[t])``. :func:`merged_spikes` turns what they list into one
spike record.
"""

from __future__ import annotations

import numpy as np

from scpg.jit import HAVE_NUMBA, numba
from scpg.results import SpikeData

if HAVE_NUMBA:

    @numba.njit(cache=True, nogil=True, inline="always")
    def tick_sender(k, t, n_cells, fired, src_ptr, src_cells):
        """Presynaptic index of candidate ``k`` of tick ``t``: cells that fired, then the tick's sources; -1: skip."""
        if k < n_cells:
            return k if fired[k] else -1
        return n_cells + src_cells[src_ptr[t] + k - n_cells]


def merged_spikes(out_steps: np.ndarray, out_cells: np.ndarray, n_out: int, src_steps: np.ndarray,
                  src_cells: np.ndarray, n_cells: int, slices: dict, n_steps: int, dt_ms: float) -> SpikeData:
    """An integer engine's listed cell spikes (the first ``n_out``) and the sources' spikes (numbered after
    the ``n_cells`` cells) as one :class:`SpikeData`, in step then cell order, stamped ``(step + 1) dt``."""
    steps = np.concatenate([out_steps[:n_out], src_steps])
    cells = np.concatenate([out_cells[:n_out], src_cells + n_cells])
    order = np.lexsort((cells, steps))
    return SpikeData((steps[order] + 1) * dt_ms, cells[order].astype(np.int32), dict(slices), n_steps * dt_ms)
