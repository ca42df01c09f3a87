"""``gelgrain rate``: compression at several speeds with and without a bond lifetime (fig. 2d)."""

from __future__ import annotations


def add_parser(sub):
    from ._mechanics_options import add_common

    p = sub.add_parser("rate", help="simulated loading-rate test: E1, E2 against v, v_t and tau",
                       description="Compress at speeds over decades with and without a bond "
                                   "lifetime; E1, E2 per v, v_t from the sigmoid fit `gelgrain "
                                   "labdata` applies to recordings, "
                                   "tau = <d>/v_t against the tau put in.")
    add_common(p, 5000, alphas="0.4,0.5,0.6,0.8,1.0", checkpoint=True)
    p.add_argument("--speeds", default="1e-5,3e-5,1e-4,3e-4,1e-3",
                   help="plate speeds [<d>/time], comma separated (>= 4 for the v_t fit)")
    p.add_argument("--bond-tau", type=float, default=1000.0,
                   help="the finite bond lifetime [time] compared with none (default 1000)")
    p.add_argument("--age-before-loading", action="store_true",
                   help="with a bond lifetime, let bonds break during the preparation too "
                        "(default: the lifetime acts from the start of the loading)")
    p.add_argument("--max-strain", type=float, default=0.1)
    p.set_defaults(func=run)


CURVES = ("strain", "stress", "plate_force", "floor_force", "bulge_strain", "bulge")


def _log_slopes(v, e) -> list:
    """d log E / d log v at each speed (NumPy gradient; NaN where E <= 0 or not finite)."""
    import numpy as np

    v = np.log(np.asarray(v, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(np.asarray(e, float))
    if v.size < 2:
        return [float("nan")] * v.size
    g = np.gradient(y, v)
    return [float(x) if np.isfinite(x) else float("nan") for x in g]


def run(args) -> int:
    import math
    from pathlib import Path

    from .._validate import check_real
    from ..io.tables import write_csv
    from ..mechanics.rate import rate_analysis, tau_label
    from ..plot import save
    from ..studies.mechanical_tests import tables as mt
    from ..studies.mechanical_tests.figures import rate_figure
    from . import _mechanics_options as mo
    from ._checks import note_replaced_run

    if args.tau is not None:
        raise ValueError(f"--tau: got {args.tau}; the rate test compares no lifetime with "
                         "--bond-tau (give the lifetime there)")
    alphas = mo.parse_floats(args.alphas, "--alphas")
    speeds = [check_real(v, "--speeds", low=0.0, low_open=True)
              for v in mo.parse_floats(args.speeds, "--speeds")]
    if len(set(speeds)) < 4:
        raise ValueError(f"--speeds: got {len(set(speeds))} distinct speed(s) {args.speeds!r}; "
                         "the sigmoid fit of v_t needs at least 4")
    bond_tau = check_real(args.bond_tau, "--bond-tau", low=0.0, low_open=True)
    eps = check_real(args.max_strain, "--max-strain", low=0.0, high=1.0, low_open=True,
                     high_open=True)
    taus = (None, bond_tau)
    points = [{"alpha": a, "v": v, "tau": t} for t in taus for v in speeds for a in alphas]
    opts, rows, akey = mo.run_tests(args, "compress", "rate", points, max_strain=eps,
                                  trajectories=False, age_before_loading=args.age_before_loading)
    out = Path(opts["out"])
    note_replaced_run(out, "rate.csv")  # the tests ran: their tables replace the old ones
    table = [{**r, "tau": tau_label(r["tau"])} for r in mt.summary(rows, CURVES)]
    branches, transitions = rate_analysis(table, akey)
    lo, hi = math.log10(min(speeds)), math.log10(max(speeds))
    brows = []
    for lab, br in branches.items():
        tr = transitions[lab]
        inside = bool(tr.ok and lo <= tr.log10_v_t <= hi)
        tin = math.inf if lab == "inf" else float(lab)
        est = tr.tau if tr.ok and tr.tau is not None else math.nan
        # the plate displacement over the fitted window, <eps_fit H0>, over v_t: the bond
        # lifetime a loading through the fit window must outlast (the paper's <d>/v_t assumes
        # one grain diameter)
        win = [r["fit_strain_end"] * r["H0"] for r in table
               if r["tau"] == lab and math.isfinite(r["fit_strain_end"])]
        est_win = (sum(win) / len(win)) / tr.v_t if win and tr.ok else math.nan
        slopes = {nm: _log_slopes([b["v"] for b in br], [b[nm] for b in br])
                  for nm in ("E1", "E2")}
        for k, b in enumerate(br):
            brows.append({"tau": lab, **b, "dlogE1_dlogv": slopes["E1"][k],
                          "dlogE2_dlogv": slopes["E2"][k], "v_t": tr.v_t, "v_t_in_range": inside,
                          "tau_est": est, "tau_est_over_tau": est / tin,
                          "tau_est_window": est_win, "tau_est_window_over_tau": est_win / tin,
                          "fit": tr.message or ("ok" if tr.ok else "failed")})
        print(f"tau = {lab}: v_t = {tr.v_t:.4g} ({'inside' if inside else 'OUTSIDE'} the "
              f"speeds), tau_est = <d>/v_t = {est:.4g}, <eps_fit H0>/v_t = {est_win:.4g} "
              f"(tau put in: {lab})")
    hdr = mt.header(opts, speeds=speeds, alphas=alphas, bond_tau=bond_tau, max_strain=eps,
                    age_before_loading=args.age_before_loading,
                    E_ranges=f"E1: mean over {akey} in [0.4, 0.5]; E2: over [0.6, 1.0]",
                    tau_est="<d>/v_t in reduced units (<d> = 1); v_t_in_range False: the "
                            "sigmoid's centre lies outside the measured speeds (no transition "
                            "resolved)",
                    tau_est_window="<eps_fit H0>/v_t: the plate displacement over the "
                                   "fitted window (mean over the compressions of this tau) "
                                   "divided by v_t",
                    dlogE_dlogv="local slope of log E against log v: near 0 a "
                                "rate-independent (quasi-static) modulus; near 1 a viscous "
                                "response (E proportional to v), not elasticity")
    write_csv(out / "rate.csv", table, header=hdr)
    write_csv(out / "rate_branches.csv", brows, header=hdr)
    save(rate_figure(brows, args.fraction), out / "rate.png", dpi=120)
    print(f"wrote {out}/rate.csv, rate_branches.csv, rate.png")
    return 0
