"""The reduced-to-laboratory unit map of ``gelgrain experiment`` and the dimensionless groups
that decide its outcome.

Reduced units of :mod:`gelgrain.mechanics` (the inertial granular engine): length <d> (the
mixture's mean diameter: the experiment mixture divides its diameters by their mean),
stiffness k_n = 1, mass rho_u <d>^3 (the uncoated sand's density is 1), time
sqrt(rho_u <d>^3 / k_n). The laboratory numbers that fix them:

* length: <d> in mm, the number-weighted mean of the two species' mean equivalent diameters
  at the mass fraction ``alpha_ref`` (0.5);
* gravity, hence time: a grain of diameter <d> (the mixture's density by volume at
  ``alpha_ref``) weighs ``w`` in reduced units (the model's dimensionless gravity G times the
  largest attractive pair force, :mod:`gelgrain.mechanics.walls`), so the reduced
  acceleration of gravity is g_r = w / m_r and one time unit is sqrt(g_r <d> / g) [s];
* force: the weight m g of that grain is ``w``, so one force unit is m g / w.

The bond lifetime the model is given (``bond_tau``) is then a laboratory time too, and the
v_t and tau_fit the rate test finds are predictions to put beside the paper's v_t ~ 0.2 mm/s
and tau ~ 1 s.
"""

from __future__ import annotations

import math

__all__ = ["groups", "inertial_number", "quasi_static", "unit_map"]

#: mass fraction of the mean grain of the unit map
ALPHA_REF = 0.5


def _reduced_weight(model) -> float:
    """Weight of a grain of mean diameter in reduced units (``gravity`` x the well's largest
    force, :func:`gelgrain.mechanics.walls.max_attractive_force`); NaN if the model has no
    attractive well."""
    from ...mechanics.walls import max_attractive_force

    try:
        fa = max_attractive_force(model["k_att"], model["rc"])
    except KeyError:
        return math.nan
    return float(model["gravity"]) * fa


def unit_map(mixture, model: dict, lab: dict, bond_tau: float | None = None) -> dict:
    """Laboratory values of the reduced units (see the module docstring).

    Returns:
        dict: ``d_mm``, ``density_g_cm3``, ``grain_weight_N``, ``reduced_weight``,
        ``length_m``, ``time_s``, ``force_N``, ``stress_Pa``, ``speed_mm_s``, ``gravity_m_s2``
        and the species' mean diameters.
    """
    x = float(mixture.convert(ALPHA_REF, "mass", "number"))
    du = mixture.uncoated.sizes.mean
    dc = mixture.coated.sizes.mean
    d_mm = x * dc + (1 - x) * du
    v_u = mixture.uncoated.sizes.mean_volume
    v_c = mixture.coated.sizes.mean_volume
    # the mixture's density by volume at alpha_ref, then a grain of diameter <d>
    rho = (x * mixture.coated.density * v_c + (1 - x) * mixture.uncoated.density * v_u) / \
        (x * v_c + (1 - x) * v_u)
    mass_g = rho * math.pi / 6.0 * d_mm ** 3 * 1e-3  # g/cm^3 x mm^3 -> g
    g = float(lab["gravity_m_s2"])
    weight_N = mass_g * 1e-3 * g
    w = _reduced_weight(model)
    force = weight_N / w if w > 0 else math.nan
    length_m = d_mm * 1e-3
    # the reduced mass of that grain (uncoated density 1) and its acceleration of gravity
    m_r = rho / mixture.uncoated.density * math.pi / 6.0
    g_r = w / m_r
    time_s = math.sqrt(g_r * length_m / g) if g_r > 0 else math.nan
    return {"alpha_ref_mass": ALPHA_REF, "alpha_ref_number": x, "d_mm": d_mm,
            "d_uncoated_mm": du, "d_coated_mm": dc, "density_g_cm3": rho,
            "grain_mass_g": mass_g, "grain_weight_N": weight_N, "reduced_weight": w,
            "gravity_m_s2": g, "length_m": length_m, "time_s": time_s, "force_N": force,
            "stress_Pa": force / length_m ** 2, "speed_mm_s": d_mm / time_s,
            "stiffness_N_m": force / length_m, "reduced_gravity": g_r,
            "density_reduced": rho / mixture.uncoated.density,
            "bond_tau_s": bond_tau * time_s if bond_tau is not None else math.nan}


def groups(model: dict, units: dict) -> dict:
    """The dimensionless groups of the model: cohesion over weight (the largest attractive
    pair force over a mean grain's weight, 1/G) and contact stiffness over weight
    (k <d> / m g)."""
    w = units["reduced_weight"]
    g = float(model["gravity"])
    return {"cohesion_over_weight": 1.0 / g if g > 0 else math.inf,
            "stiffness_over_weight": 1.0 / w if w > 0 else math.nan}


def inertial_number(v: float, height: float, stress: float, units: dict) -> dict:
    """How quasi-static a loading at plate speed ``v`` is, for a sample of height ``height``
    under the stress ``stress`` (reduced units).

    * ``I_model``: the inertial number (v/H) <d> sqrt(rho / P) in reduced units, rho the
      grains' density and P the stress (quasi-static: I < 1e-3, GDR MiDi 2004);
    * ``I_lab``: the same in laboratory units (equal to I_model: a check of the unit map).
    """
    rate = v / height
    i_model = rate * math.sqrt(units["density_reduced"] / stress) if stress > 0 else math.inf
    p_pa = stress * units["stress_Pa"]
    rho = units["density_g_cm3"] * 1e3  # kg/m^3
    rate_lab = rate / units["time_s"]
    i_lab = rate_lab * units["length_m"] * math.sqrt(rho / p_pa) if p_pa > 0 else math.inf
    return {"strain_rate": rate, "I_model": i_model, "I_lab": i_lab, "stress_Pa": p_pa}


def quasi_static(branches_inf: list, rows_inf: list, akey: str = "alpha_mass") -> dict:
    """Rate independence with permanent bonds: the relative change of E1, E2 and of E at
    every alpha between the slowest speed and the speed nearest to ten times it (a decade);
    moduli ~0 at the slowest speed (below 1e-6 of the largest: no network) are left out.

    Returns:
        dict with ``v_lo``, ``v_hi``, ``changes`` ({name: relative change}), ``max_change``.
    """
    speeds = sorted({b["v"] for b in branches_inf})
    if len(speeds) < 2:
        return {"v_lo": math.nan, "v_hi": math.nan, "changes": {}, "max_change": math.nan}
    v0 = speeds[0]
    v1 = min(speeds[1:], key=lambda v: abs(math.log10(v / v0) - 1.0))
    out = {}
    top = max((abs(r["E"]) for r in rows_inf if math.isfinite(r["E"])), default=0.0)
    floor = 1e-6 * top  # below it a modulus is ~0 (no network): no relative change
    b0 = next(b for b in branches_inf if b["v"] == v0)
    b1 = next(b for b in branches_inf if b["v"] == v1)
    for nm in ("E1", "E2"):
        if math.isfinite(b0[nm]) and b0[nm] > floor and math.isfinite(b1[nm]):
            out[nm] = abs(b1[nm] - b0[nm]) / abs(b0[nm])
    for a in sorted({r[akey] for r in rows_inf}):
        e0 = [r["E"] for r in rows_inf if r[akey] == a and r["v"] == v0]
        e1 = [r["E"] for r in rows_inf if r[akey] == a and r["v"] == v1]
        e0 = [e for e in e0 if math.isfinite(e)]
        e1 = [e for e in e1 if math.isfinite(e)]
        if e0 and e1:
            m0, m1 = sum(e0) / len(e0), sum(e1) / len(e1)
            if m0 > floor:
                out[f"E({akey}={a:g})"] = abs(m1 - m0) / m0
    vals = [v for v in out.values() if math.isfinite(v)]
    return {"v_lo": v0, "v_hi": v1, "changes": out,
            "max_change": max(vals) if vals else math.nan}
