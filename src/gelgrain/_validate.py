"""Input conversion and checks shared by every public entry point (freud's ``_convert_array``)."""

from __future__ import annotations

import numbers

import numpy as np


def convert_array(x, name: str, shape: tuple, dtype=np.float64, finite: bool = True) -> np.ndarray:
    """Return ``x`` as a C-contiguous array of ``dtype``, checking its shape.

    Args:
        x: array-like input.
        name (str): argument name used in error messages.
        shape (tuple): expected shape; ``None`` entries match any length.
        dtype: numpy dtype to convert to.
        finite (bool): reject NaN and infinite values.

    Raises:
        ValueError: wrong number of dimensions, wrong shape, or non-finite values.
    """
    try:
        arr = np.ascontiguousarray(x, dtype=dtype)
    except (TypeError, ValueError) as exc:
        want = np.dtype(dtype).name
        raise TypeError(f"{name}: cannot convert to an array of {want}: {exc}") from exc
    if arr.ndim != len(shape):
        raise ValueError(
            f"{name}: array.ndim = {arr.ndim} (shape {arr.shape}); expected ndim = {len(shape)} "
            f"(shape {_fmt_shape(shape)})"
        )
    for got, want in zip(arr.shape, shape, strict=True):
        if want is not None and got != want:
            raise ValueError(f"{name}: shape {arr.shape}; expected {_fmt_shape(shape)}")
    if finite and arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
        bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ValueError(f"{name}: {bad} non-finite value(s) (NaN or inf); expected finite numbers")
    return arr


def _fmt_shape(shape) -> str:
    inner = ", ".join("N" if s is None else str(s) for s in shape)
    return "(" + inner + ("," if len(shape) == 1 else "") + ")"


def check_real(value, name: str, *, low=None, high=None, low_open=False, high_open=False) -> float:
    """Check that ``value`` is a finite real number inside the given bounds and return it.

    Args:
        value: the value to check.
        name (str): argument name for the message.
        low, high: bounds (None for unbounded).
        low_open, high_open (bool): exclude the bound itself.
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        kind = type(value).__name__
        raise TypeError(f"{name}: got {value!r} of type {kind}; expected a real number")
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name}: got {v}; expected a finite number")
    lo_bad = low is not None and (v <= low if low_open else v < low)
    hi_bad = high is not None and (v >= high if high_open else v > high)
    if lo_bad or hi_bad:
        lb = "(" if low_open else "["
        hb = ")" if high_open else "]"
        lo = "-inf" if low is None else repr(low)
        hi = "inf" if high is None else repr(high)
        raise ValueError(f"{name}: got {v!r}; expected a value in {lb}{lo}, {hi}{hb}")
    return v


def check_int(value, name: str, *, low=None, high=None) -> int:
    """Check that ``value`` is an integer in [low, high] and return it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            kind = type(value).__name__
            raise TypeError(f"{name}: got {value!r} of type {kind}; expected an integer")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        lo = "-inf" if low is None else low
        hi = "inf" if high is None else high
        raise ValueError(f"{name}: got {v}; expected an integer in [{lo}, {hi}]")
    return v
