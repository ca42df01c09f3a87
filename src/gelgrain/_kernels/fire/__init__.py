"""FIRE energy minimisation and the overdamped integrator's loop, in numba (the driver:
:mod:`.driver`; the package's modules by job are listed there)."""

from .driver import fire_minimize
from .lists import resort_and_build
from .rules import (
    N_PARAMS,
    N_STATE,
    P_DT0,
    P_MASS,
    REASON_ENERGY,
    REASON_FORCE,
    REASON_MAX_STEPS,
    S_STEPS,
    VARIANT_OVERDAMPED,
)

__all__ = ["N_PARAMS", "N_STATE", "P_DT0", "P_MASS", "REASON_ENERGY", "REASON_FORCE",
           "REASON_MAX_STEPS", "S_STEPS", "VARIANT_OVERDAMPED", "fire_minimize",
           "resort_and_build"]
