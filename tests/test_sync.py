"""The spin barrier and guarded team start of persistent parallel regions (_kernels.sync)."""

import numba
import numpy as np
import pytest
from numba import njit, prange

from gelgrain._config import num_threads
from gelgrain._kernels import sync as ks


@njit(parallel=True)
def _phases(nthr, m, limit):
    """m phases: each member writes its phase number, then (after a barrier) checks every
    member's, then a second barrier. Returns per member: joined, mismatches seen."""
    sync = np.zeros(ks.SYNC_SIZE, np.int64)
    data = np.full(nthr * 8, -1)
    out = np.zeros((nthr, 2), np.int64)
    for t in prange(nthr):
        if ks.team_join(sync, nthr, limit):
            out[t, 0] = 1
            gen = 0
            bad = 0
            for k in range(m):
                data[8 * t] = k
                gen = ks.barrier(sync, nthr, gen)
                for u in range(nthr):
                    if data[8 * u] != k:
                        bad += 1
                gen = ks.barrier(sync, nthr, gen)
            out[t, 1] = bad
    return out


@njit
def _atomics():
    a = np.zeros(4, np.int64)
    r0 = ks.atomic_add(a, 1, 5)
    r1 = ks.atomic_add(a, 1, -2)
    r2 = ks.atomic_cas(a, 1, 7, 9)  # fails: a[1] is 3
    r3 = ks.atomic_cas(a, 1, 3, 9)
    ks.atomic_store(a, 2, 11)
    return r0, r1, r2, r3, ks.atomic_load(a, 1), ks.atomic_load(a, 2), a[0], a[3]


def test_atomic_operations_return_old_values():
    assert _atomics() == (0, 5, 3, 3, 9, 11, 0, 0)


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="needs 2 numba threads")
def test_barrier_orders_every_phase_on_two_threads():
    """Every member sees every other's write of the phase before the barrier, never a stale
    or a later one (the second barrier keeps the next phase's writes out)."""
    with num_threads(2):
        out = _phases(2, 20000, 1 << 24)
    assert out[:, 0].tolist() == [1, 1]
    assert out[:, 1].tolist() == [0, 0]


def test_team_join_gives_up_when_the_iterations_run_one_after_another():
    """On one thread the prange's two iterations run in turn: the first cannot meet the
    second, gives up after its spin limit and poisons the counter, so the second does not
    wait either; neither runs the phases (no deadlock)."""
    with num_threads(1):
        out = _phases(2, 5, 1000)
    assert out.tolist() == [[0, 0], [0, 0]]
