"""Memory guard: estimate what a command needs before it allocates, refuse what cannot fit.

A run that outgrows the machine is killed by the kernel with no message (exit 137) after minutes
of work; the guard compares an estimate with the memory the machine has available now and
refuses at once, naming both.

The per-grain costs are peak resident memory (``ru_maxrss``) against N, measured on runs of
N = 2 x 10^4 and 8 x 10^4 grains (the slope; the interpreter, numba's compiled kernels and
matplotlib make the fixed part): ``paper_protocol`` 0.7 kB per grain, ``gelgrain reproduce
--no-rigidity`` (one packing, two draws) 1.8 kB per grain; ``gelgrain slump`` peaked at 280 MiB
for both N = 4000 and 16000 (the fixed part dominates there), so the mechanics commands use the
reproduce figure per grain of their bulk packing (1.3 N grains). The constants below round these
up, so the guard refuses only runs that certainly do not fit.
"""

from __future__ import annotations

import os

from .errors import GelgrainError

__all__ = ["BYTES_PER_GRAIN", "FIXED_BYTES", "InsufficientMemoryError", "available_memory",
           "check_memory", "estimate_memory"]

#: bytes per grain of each command's peak memory (rounded-up measurements, see above)
BYTES_PER_GRAIN = {"pack": 1024, "reproduce": 2048, "mechanics": 2048}
#: the process before any grain: Python, numpy, numba's kernels, matplotlib
FIXED_BYTES = 300 * 2**20


class InsufficientMemoryError(GelgrainError, MemoryError):
    """The estimated memory of a run exceeds the machine's available memory."""


def available_memory() -> int | None:
    """Bytes the machine can give a new allocation now without swapping: ``MemAvailable`` of
    ``/proc/meminfo``, else the free physical pages (``os.sysconf``); None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_AVPHYS_PAGES")) * int(os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return None


def estimate_memory(command: str, n_grains: int) -> int:
    """Estimated peak bytes of ``command`` (a key of :data:`BYTES_PER_GRAIN`) on ``n_grains``."""
    return FIXED_BYTES + BYTES_PER_GRAIN[command] * int(n_grains)


def _fmt(b: float) -> str:
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20)):
        if b >= size:
            return f"{b / size:.3g} {unit}"
    return f"{b / 2**10:.3g} KiB"


def check_memory(command: str, n_grains: int, option: str = "--n") -> int:
    """Raise :class:`InsufficientMemoryError` when ``command`` on ``n_grains`` grains cannot
    fit in the available memory; returns the estimate in bytes.

    Args:
        command (str): ``"pack"``, ``"reproduce"`` or ``"mechanics"``.
        n_grains (int): grains the run holds at once.
        option (str): the option that set the size, for the message.
    """
    need = estimate_memory(command, n_grains)
    have = available_memory()
    if have is not None and need > have:
        raise InsufficientMemoryError(
            f"{option}: {n_grains} grains need about {_fmt(need)} "
            f"({BYTES_PER_GRAIN[command]} bytes per grain + {_fmt(FIXED_BYTES)}); this machine "
            f"has {_fmt(have)} available: use fewer grains or a larger machine")
    return need
