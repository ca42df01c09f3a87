"""``gelgrain labdata``: recorded laboratory force-displacement curves -> Young's moduli and v_t
(real measurements; the simulated tests are ``slump``, ``compress``, ``shear`` and ``rate``)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path


def _pair(text):
    try:
        lo, hi = (float(x) for x in text.split(","))
    except ValueError:
        raise ValueError(f"expected LOW,HIGH (e.g. 0.4,0.5); got {text!r}") from None
    return (lo, hi)


def add_parser(sub):
    p = sub.add_parser(
        "labdata", help="Young's moduli, E1/E2 and v_t from recorded laboratory compression "
                        "tests (real lab data)",
        description="Fit the initial Young's modulus of every laboratory recording listed in a "
                    "manifest, aggregate per coated fraction and speed, and fit the transition "
                    "speed. For simulated tests see slump, compress, shear and rate.")
    p.add_argument("folder", help="folder with the recordings (CSV or whitespace text)")
    p.add_argument("--manifest", default=None,
                   help="TOML or CSV manifest (default FOLDER/manifest.toml or manifest.csv)")
    p.add_argument("--out", default="labdata_out", help="output folder (default labdata_out)")
    p.add_argument("--e1-range", default="0.4,0.5", help="alpha range of E1 (default 0.4,0.5)")
    p.add_argument("--e2-range", default="0.6,1.0", help="alpha range of E2 (default 0.6,1.0)")
    p.add_argument("--alpha-basis", choices=["mass", "number"], default="mass",
                   help="fraction the ranges refer to (default mass, the paper's)")
    p.add_argument("--grain-size", type=float, default=None,
                   help="mean grain size <d> [mm] for tau = <d>/v_t")
    p.add_argument("--resolution", type=float, default=None,
                   help="force resolution [N] (default: manifest, else 0.001)")
    p.add_argument("--density-coated", type=float, default=None,
                   help="coated grain density [g/cm^3] (default 2.26)")
    p.add_argument("--density-uncoated", type=float, default=None,
                   help="uncoated grain density [g/cm^3] (default 2.62)")
    p.add_argument("--max-strain", type=float, default=None, help="fit only up to this strain")
    p.add_argument("--p-value", type=float, default=0.05,
                   help="false-rejection probability of the linearity test (default 0.05)")
    p.add_argument("--skip-bad", action="store_true",
                   help="flag unreadable recordings in moduli.csv instead of stopping")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--simulation", default=None, metavar="CSV",
                   help="simulated E(alpha) table with columns alpha, E (and E_err), e.g. the "
                        "compress.csv of `gelgrain compress`; overlaid on the lab E(alpha) in "
                        "lab_vs_simulation.png (each series normalised by its maximum)")
    p.add_argument("--overlay-speed", type=float, default=None,
                   help="lab speed v [mm/s] drawn in the overlay (default: the slowest)")
    p.add_argument("--allow-folder", action="append", default=[], metavar="DIR",
                   help="also read recordings listed in the manifest from DIR (by default only "
                        "files inside FOLDER are read); may be repeated")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..labdata.analysis import LabParams, analyze
    from ..labdata.manifest import read_manifest
    from ..labdata.report import write_outputs
    from . import _checks as ck

    folder = Path(args.folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"FOLDER: {folder} is not a directory")
    # every value and input is checked before anything is written
    ck.check_output_dir(args.out, "--out")
    ck.probability(args.p_value, "--p-value")
    ck.positive(args.max_strain, "--max-strain", "a strain > 0")
    ck.positive(args.grain_size, "--grain-size", "a grain size > 0 [mm]")
    ck.positive(args.resolution, "--resolution", "a force resolution > 0 [N]")
    ck.positive(args.density_coated, "--density-coated", "a density > 0 [g/cm^3]")
    ck.positive(args.density_uncoated, "--density-uncoated", "a density > 0 [g/cm^3]")
    ck.positive(args.overlay_speed, "--overlay-speed", "a speed > 0 [mm/s]")
    if args.overlay_speed is not None and args.simulation is None:
        raise ValueError("--overlay-speed: given without --simulation; it picks the lab speed "
                         "of the simulation overlay")
    sim = read_simulation_table(args.simulation) if args.simulation is not None else None
    ck.note_replaced_run(args.out, "moduli.csv")
    mpath = args.manifest
    if mpath is None:
        for cand in ("manifest.toml", "manifest.csv"):
            if (folder / cand).is_file():
                mpath = folder / cand
                break
        else:
            raise FileNotFoundError(f"no --manifest given and no manifest.toml/manifest.csv in "
                                    f"{folder}")
    manifest = read_manifest(mpath, density_coated=args.density_coated,
                             density_uncoated=args.density_uncoated,
                             resolution_N=args.resolution)
    from ..io.paths import check_inside

    for e in manifest.entries:
        where = f"{mpath} " + (f"entry/line {e.line}" if e.line else f"entry {e.file!r}")
        check_inside(folder / e.file, [folder, *args.allow_folder], where)
    params = LabParams(resolution_N=manifest.resolution_N, p_value=args.p_value,
                       max_strain=args.max_strain, e1_range=_pair(args.e1_range),
                       e2_range=_pair(args.e2_range), alpha_basis=args.alpha_basis,
                       mean_grain_size_mm=args.grain_size, skip_bad=args.skip_bad)
    progress = None
    if not args.quiet:
        def progress(i, n, fr):
            E = f"E = {fr.fit.E * 1e-3:.4g} ± {fr.fit.E_err * 1e-3:.2g} kPa" if fr.fit else \
                "not fitted"
            flags = f"  [{'; '.join(fr.flags)}]" if fr.flags else ""
            print(f"  [{i}/{n}] {fr.entry.file}: {E}{flags}", flush=True)
    result = analyze(manifest, folder, params, progress=progress)
    overlay_v = _overlay_speed(result, args.overlay_speed) if sim is not None else None
    command = "gelgrain " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv else None
    paths = write_outputs(result, args.out, folder=folder, command=command,
                          figures=not args.no_figures)
    if args.simulation is not None:
        paths["overlay"] = _overlay(result, sim, args.simulation, overlay_v, args.out)
    tr = result.transition
    n_fit = sum(fr.fit is not None for fr in result.files)
    msg = f"wrote {args.out}: {n_fit}/{len(result.files)} recordings fitted"
    if tr.ok:
        msg += f", v_t = {tr.v_t:.3g} ± {tr.v_t_err:.2g} mm/s"
        if tr.tau is not None:
            msg += f", tau = {tr.tau:.3g} s"
    else:
        msg += f" ({tr.message})"
    print(msg)
    if not args.quiet:
        print("  " + ", ".join(Path(p).name for p in paths.values()))
    return 0


def read_simulation_table(path):
    """Read ``alpha, E[, E_err]`` columns of a CSV (lines starting with # are comments)."""
    import csv

    import numpy as np

    path = Path(path)
    if not path.is_file():
        what = "is a folder" if path.is_dir() else "does not exist"
        raise FileNotFoundError(f"--simulation: {path} {what}; expected a CSV file")
    try:
        with open(path, newline="") as fh:
            lines = [ln for ln in fh if not ln.startswith("#") and ln.strip()]
    except UnicodeDecodeError:
        raise ValueError(f"--simulation: {path} is not a text file; expected a CSV") from None
    rows = list(csv.DictReader(lines))
    if not rows or "alpha" not in rows[0] or "E" not in rows[0]:
        raise ValueError(f"--simulation: {path} needs columns 'alpha' and 'E'; found "
                         f"{list(rows[0]) if rows else 'no rows'}")
    def col(name):
        try:
            return np.array([float(r[name]) if r.get(name, "") not in ("", None) else np.nan
                             for r in rows])
        except ValueError:
            raise ValueError(f"--simulation: {path}: column {name!r} holds a value that is not "
                             "a number") from None
    return col("alpha"), col("E"), (col("E_err") if "E_err" in rows[0] else None)


def _overlay_speed(result, speed):
    """The lab speed of the overlay: ``speed`` when the recordings have it, else the slowest."""
    import math

    speeds = sorted({r["v"] for r in result.summary})
    if not speeds:
        raise ValueError("--simulation: no fitted laboratory recordings to overlay")
    if speed is None:
        return speeds[0]
    for s in speeds:
        if math.isclose(s, speed, rel_tol=1e-6):
            return s
    raise ValueError(f"--overlay-speed: got {speed:g} mm/s; the recordings have speeds "
                     f"{', '.join(f'{s:g}' for s in speeds)} mm/s")


def _overlay(result, sim, sim_path, v, out):
    """Draw lab E(alpha) at speed ``v`` against the simulated E(alpha) ``sim``; returns the
    PNG path."""
    import numpy as np

    from ..io.atomic import atomic_write
    from ..labdata.plots import plot_lab_vs_simulation

    sa, sE, serr = sim
    rows = sorted((r for r in result.summary if r["v"] == v), key=lambda r: r["alpha"])
    la = np.array([r["alpha"] for r in rows], float)
    lE = np.array([r["E_mean"] for r in rows], float)
    lerr = np.array([r["E_std"] for r in rows], float)
    ax = plot_lab_vs_simulation(la, lE, sa, sE, lab_err=lerr, sim_err=serr,
                                lab_label=f"experiment, v = {v:g} mm/s",
                                sim_label=f"simulation ({Path(sim_path).name})")
    path = Path(out) / "lab_vs_simulation.png"
    with atomic_write(path) as tmp:
        ax.figure.savefig(tmp, dpi=150, format="png")
    return path
