"""Loading-rate test, the paper's figure 2d: compression at speeds over decades, with and without
a finite bond lifetime tau.

For every (tau, v, alpha) one compression (:func:`gelgrain.mechanics.compress.compress`) gives E;
E1 and E2 per speed follow :func:`gelgrain.analysis.loading_rate.branch_moduli` and the transition
speed v_t the laboratory sigmoid fit :func:`gelgrain.analysis.loading_rate.fit_transition` (which
needs at least 4 speeds). The estimate ``tau_est = <d> / v_t`` (with <d> = 1, reduced units) is
compared with the tau put in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .._validate import check_real
from ..analysis.loading_rate import fit_transition
from .compress import branch_moduli, compress
from .samples import Sample
from .simulation import MechanicsParams

__all__ = ["RateResult", "rate_analysis", "rate_sweep", "tau_estimates", "tau_label"]


@dataclass
class RateResult:
    """Result of :func:`rate_sweep`.

    Attributes:
        rows (list of dict): one per compression: tau, v, alpha, E, E_err, settle_ratio.
        branches (dict): ``{tau_label: [branch row per v]}`` (E1, E2 ...).
        transitions (dict): ``{tau_label: TransitionFit}``; ``tau_est`` = TransitionFit.tau.
        params (dict)
    """

    rows: list
    branches: dict
    transitions: dict
    params: dict = field(default_factory=dict)


def _label(tau):
    return "inf" if tau is None else f"{tau:g}"


def rate_sweep(samples: dict, speeds, taus=(None,), params: MechanicsParams | None = None, *,
               max_strain: float = 0.1, progress=None, **compress_kw) -> RateResult:
    """Compress each sample at each speed for each bond lifetime.

    Args:
        samples (dict): ``{alpha: Sample}``.
        speeds (sequence of float): plate speeds [length/time], > 0.
        taus (sequence): bond lifetimes [time] (None: no lifetime).
        params (MechanicsParams): model (its ``tau`` is replaced by each entry of ``taus``).
        max_strain (float): final strain of each compression.
        progress: optional callable(done, total, label).
        **compress_kw: passed to :func:`compress`.
    """
    params = params or MechanicsParams()
    speeds = [check_real(v, "speeds", low=0.0, low_open=True) for v in speeds]
    if not speeds:
        raise ValueError("speeds: empty; expected at least one speed")
    rows = []
    total = len(taus) * len(speeds) * len(samples)
    done = 0
    for tau in taus:
        prm = MechanicsParams(**{**params.__dict__, "tau": tau})
        for v in speeds:
            for alpha, s in sorted(samples.items()):
                if not isinstance(s, Sample):
                    raise TypeError(f"samples[{alpha}]: got {type(s).__name__}; expected Sample")
                r = compress(s, prm, v=v, max_strain=max_strain, **compress_kw)
                rows.append({"tau": _label(tau), "v": v, "alpha": float(alpha), "E": r.E,
                             "E_err": r.fit.E_err if r.fit is not None else math.nan,
                             "settle_ratio": r.settle_ratio, "message": r.message})
                done += 1
                if progress is not None:
                    progress(done, total, f"tau={_label(tau)} v={v:g} alpha={alpha:g}")
    branches, transitions = rate_analysis(rows)
    info = {"params": params.as_dict(), "speeds": speeds, "taus": [_label(t) for t in taus],
            "alphas": sorted(float(a) for a in samples), "max_strain": max_strain,
            "n": {str(a): s.n for a, s in samples.items()}}
    return RateResult(rows=rows, branches=branches, transitions=transitions, params=info)


def rate_analysis(rows, akey: str = "alpha") -> tuple[dict, dict]:
    """E1/E2 per speed and the transition fit per bond lifetime from compression rows.

    Args:
        rows (list of dict): one per compression with ``tau`` (a label: ``"inf"`` or the
            lifetime), ``v``, ``akey`` (the coated fraction), ``E`` and ``E_err``.
        akey (str): the alpha column (the E1/E2 ranges apply to it).

    Returns:
        (branches, transitions): ``{tau_label: [branch row per v]}`` and
        ``{tau_label: TransitionFit}`` (:func:`gelgrain.analysis.loading_rate.fit_transition`
        with <d> = 1, so ``TransitionFit.tau = <d> / v_t`` in reduced units).
    """
    branches, transitions = {}, {}
    labels = list(dict.fromkeys(r["tau"] for r in rows))
    for lab in labels:
        speeds = sorted({r["v"] for r in rows if r["tau"] == lab})
        br = []
        for v in speeds:
            sel = [r for r in rows if r["tau"] == lab and r["v"] == v]
            br.append(branch_moduli([r[akey] for r in sel], [r["E"] for r in sel], v=v,
                                    E_err=[r["E_err"] for r in sel]))
        branches[lab] = br
        transitions[lab] = fit_transition(br, mean_grain_size_mm=1.0)
    return branches, transitions


def tau_label(tau) -> str:
    """``"inf"`` for no lifetime, else ``f"{tau:g}"``."""
    return _label(tau)


def tau_estimates(result: RateResult) -> dict:
    """``{tau_label: (tau_in, tau_est)}`` with tau_est = <d>/v_t (NaN when the fit failed)."""
    out = {}
    for lab, tr in result.transitions.items():
        tin = math.inf if lab == "inf" else float(lab)
        out[lab] = (tin, tr.tau if tr.ok and tr.tau is not None else math.nan)
    return out

