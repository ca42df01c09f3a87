"""Exception classes and kernel status bits.

Kernels cannot raise inside ``prange``; they return an integer status bitmask that
:func:`raise_for_status` turns into one of these exceptions.
"""

from __future__ import annotations


class GelgrainError(Exception):
    """Base class of gelgrain's own exceptions."""


class ConvergenceError(GelgrainError, RuntimeError):
    """A minimisation or protocol did not reach its target."""


class NeighborListError(GelgrainError, RuntimeError):
    """The neighbour list cannot be built for this box and cutoff."""


class NonFiniteError(GelgrainError, FloatingPointError):
    """A position, force or energy became NaN or infinite."""


STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOX_TOO_SMALL = 2


def raise_for_status(status: int, where: str) -> None:
    """Raise the exception that matches a kernel status bitmask.

    Args:
        status (int): bitmask returned by a kernel.
        where (str): name of the operation, used in the message.
    """
    status = int(status)
    if status & STATUS_NONFINITE:
        raise NonFiniteError(
            f"{where}: a position or force became NaN/inf; check the input positions and the "
            "time step"
        )
    if status & STATUS_BOX_TOO_SMALL:
        raise NeighborListError(
            f"{where}: the interaction cutoff plus skin exceeds half the box width; use a larger "
            "box (more particles) or a smaller skin"
        )
