"""Synthetic compression recordings with known Young's moduli (for tests, docs and demos).

A curve has a seating toe (stress quadratic in strain up to ``toe_strain``), a linear region of
slope ``E`` and an exponential stiffening beyond ``stiff_strain``; the stress and its first
derivative are continuous:

.. math::

    \\sigma(\\varepsilon) = E \\begin{cases}
        \\varepsilon^2 / (2 \\varepsilon_t) & \\varepsilon < \\varepsilon_t \\\\
        \\varepsilon - \\varepsilon_t / 2 & \\varepsilon_t \\le \\varepsilon < \\varepsilon_s \\\\
        \\varepsilon - \\varepsilon_t / 2 + \\varepsilon_c (e^{x} - 1 - x),
            \\ x = (\\varepsilon - \\varepsilon_s)/\\varepsilon_c & \\varepsilon \\ge \\varepsilon_s
    \\end{cases}

The force gets a baseline offset, Gaussian noise and quantisation to the gauge resolution.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .._validate import check_int, check_real
from ..io.atomic import atomic_write
from .manifest import CYLINDER_DIAMETER_MM, CYLINDER_HEIGHT_MM

__all__ = ["make_dataset", "model_stress", "sigmoid_modulus", "synthetic_recording"]


def model_stress(strain, E: float, toe_strain: float = 0.002, stiff_strain: float = 0.02,
                 stiff_scale: float = 0.01):
    """Stress of the model curve (see the module docstring).

    Args:
        strain ((N,) float): strain from the contact point [dimensionless].
        E (float): Young's modulus of the linear region [Pa].
        toe_strain (float): extent of the toe region [dimensionless].
        stiff_strain (float): onset of the stiffening [dimensionless].
        stiff_scale (float): strain scale of the exponential stiffening [dimensionless].

    Returns:
        (N,) float: stress [Pa] (zero for negative strain).
    """
    e = np.maximum(np.asarray(strain, dtype=np.float64), 0.0)
    et = max(toe_strain, 1e-300)
    s = np.where(e < toe_strain, e * e / (2.0 * et), e - 0.5 * toe_strain)
    xx = np.maximum(e - stiff_strain, 0.0) / stiff_scale
    s = s + stiff_scale * np.expm1(xx) - stiff_scale * xx
    return E * s


def synthetic_recording(E: float, *, v_mm_s: float = 0.01, height_mm: float = CYLINDER_HEIGHT_MM,
                        diameter_mm: float = CYLINDER_DIAMETER_MM, n_samples: int = 600,
                        pre_strain: float = 0.004, max_strain: float = 0.03,
                        toe_strain: float = 0.002, stiff_strain: float = 0.02,
                        stiff_scale: float = 0.01, noise_N: float = 0.002,
                        baseline_N: float = 0.01, resolution_N: float = 1e-3, seed=None):
    """One recording: time [s], displacement [mm], force [N] of a cylinder compressed at v.

    The plate travels ``pre_strain * H0`` before touching the sample and stops at
    ``max_strain`` beyond contact.

    Args:
        E (float): true Young's modulus [Pa]; 0 gives a collapsed sample (no load).
        v_mm_s (float): plate speed [mm/s].
        height_mm, diameter_mm (float): cylinder size [mm].
        n_samples (int): number of samples.
        pre_strain, max_strain, toe_strain, stiff_strain, stiff_scale (float): strains
            [dimensionless].
        noise_N (float): force noise standard deviation [N].
        baseline_N (float): force offset (untared gauge) [N].
        resolution_N (float): force quantisation [N] (0: none).
        seed: seed of ``numpy.random.default_rng``.

    Returns:
        tuple: ``(time [s], displacement [mm], force [N])`` arrays.
    """
    E = check_real(E, "E", low=0.0)
    n_samples = check_int(n_samples, "n_samples", low=10)
    rng = np.random.default_rng(seed)
    d_total = (pre_strain + max_strain) * height_mm
    t = np.linspace(0.0, d_total / v_mm_s, n_samples)
    d = v_mm_s * t
    strain = d / height_mm - pre_strain
    area = math.pi * (0.5e-3 * diameter_mm) ** 2
    stress = model_stress(strain, E, toe_strain, stiff_strain, stiff_scale)
    f = baseline_N + stress * area + noise_N * rng.standard_normal(n_samples)
    if resolution_N > 0:
        f = np.round(f / resolution_N) * resolution_N
    return t, d, f


def sigmoid_modulus(v, E_low: float, E_high: float, v_t: float, width: float):
    """``E_low + (E_high - E_low) / (1 + exp(-(log10 v - log10 v_t) / width))``.

    Args:
        v ((N,) float): speed [mm/s]; E_low, E_high [Pa]; v_t [mm/s]; width [decades].
    """
    lv = np.log10(np.asarray(v, dtype=np.float64))
    return E_low + (E_high - E_low) / (1.0 + np.exp(-(lv - math.log10(v_t)) / width))


def make_dataset(folder, *, alphas=(0.3, 0.4, 0.45, 0.5, 0.6, 0.8, 1.0),
                 speeds=(0.005, 0.02, 0.05, 0.1, 0.2, 0.4, 1.0, 2.0), n_trials: int = 3,
                 E1=(20e3, 100e3), E2=(60e3, 300e3), v_t: float = 0.2, width: float = 0.1,
                 alpha_c: float = 0.55, alpha_collapse: float = 0.3, scatter: float = 0.03,
                 noise_N: float = 0.002, n_samples: int = 400, manifest: str = "toml",
                 seed: int = 0) -> dict:
    """Write a folder of synthetic recordings and their manifest.

    E(alpha, v) is ``sigmoid_modulus(v, *E1, v_t, width)`` for ``alpha < alpha_c`` and the same
    with ``E2`` above; each trial is scattered by a relative ``scatter`` (Gaussian). Samples
    with ``alpha <= alpha_collapse`` collapse (no load). Files alternate between CSV with a
    ``time [s], displacement [mm], force [N]`` header and whitespace text in m and mN, so both
    readers are exercised.

    Args:
        folder: output folder (created).
        alphas (sequence of float): mass fractions of coated grains [dimensionless].
        speeds (sequence of float): plate speeds [mm/s].
        n_trials (int): trials per (alpha, v).
        E1, E2 (pair of float): (low-speed, high-speed) moduli of the two branches [Pa].
        v_t (float): transition speed [mm/s]; width (float): sigmoid width [decades].
        alpha_c (float): alpha where E jumps from the E1 to the E2 branch.
        alpha_collapse (float): alphas at or below it collapse.
        scatter (float): relative trial-to-trial scatter of E [dimensionless].
        noise_N (float): force noise [N]; n_samples (int): samples per recording.
        manifest (str): ``"toml"`` or ``"csv"``.
        seed (int): random seed.

    Returns:
        dict: ``manifest`` (path), ``files`` (list of dicts with file, alpha, v, trial, E),
        and the generating parameters.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    rows = []
    k = 0
    for v in speeds:
        for a in alphas:
            for trial in range(1, n_trials + 1):
                branch = E1 if a < alpha_c else E2
                E_mean = float(sigmoid_modulus(v, branch[0], branch[1], v_t, width))
                E = 0.0 if a <= alpha_collapse else E_mean * (1 + scatter * rng.standard_normal())
                t, d, f = synthetic_recording(E, v_mm_s=v, noise_N=noise_N, n_samples=n_samples,
                                              seed=rng.integers(2**31))
                if k % 2 == 0:
                    name = f"a{a:.2f}_v{v:g}_t{trial}.csv"
                    body = "time [s],displacement [mm],force [N]\n" + "".join(
                        f"{ti:.4f},{di:.5f},{fi:.4f}\n" for ti, di, fi in zip(t, d, f, strict=True))
                else:
                    name = f"a{a:.2f}_v{v:g}_t{trial}.txt"
                    body = "# synthetic recording\nt_s  disp_m  force_mN\n" + "".join(
                        f"{ti:.4f}  {di * 1e-3:.8f}  {fi * 1e3:.2f}\n"
                        for ti, di, fi in zip(t, d, f, strict=True))
                with atomic_write(folder / name) as tmp:
                    tmp.write_text(body)
                rows.append({"file": name, "alpha": float(a), "v": float(v), "trial": trial,
                             "E": E, "E_mean": 0.0 if a <= alpha_collapse else E_mean})
                k += 1
    if manifest == "toml":
        mpath = folder / "manifest.toml"
        lines = ["# synthetic dataset (gelgrain.labdata.synthetic.make_dataset)",
                 "[defaults]", 'alpha_kind = "mass"', 'geometry = "cylinder"', ""]
        for r in rows:
            lines += ["[[file]]", f'name = "{r["file"]}"', f"alpha = {r['alpha']}",
                      f"v = {r['v']}", f"trial = {r['trial']}", ""]
        text = "\n".join(lines)
    elif manifest == "csv":
        mpath = folder / "manifest.csv"
        text = "file,alpha,alpha_kind,v,trial\n" + "".join(
            f"{r['file']},{r['alpha']},mass,{r['v']},{r['trial']}\n" for r in rows)
    else:
        raise ValueError(f"manifest: got {manifest!r}; expected 'toml' or 'csv'")
    with atomic_write(mpath) as tmp:
        tmp.write_text(text)
    return {"manifest": mpath, "files": rows, "E1": tuple(E1), "E2": tuple(E2), "v_t": v_t,
            "width": width, "alpha_c": alpha_c, "seed": seed}
