"""The percolation study of Fujio et al. (figures 4 and 5): ``gelgrain reproduce``.

For each of ``n_configs`` packings made by :func:`gelgrain.protocols.paper_protocol` and each of
``n_replacements`` independent replacement draws, coated grains are added in the draw's random
order and the connectivity and rigid-proxy observables are recorded at every alpha of the grid
by one Newman-Ziff pass (:class:`gelgrain.analysis.percolation.NewmanZiff`), for each contact
factor r_c of the sweep. The result is aggregated per alpha into the paper's mean +- standard
deviation over the ``n_configs * n_replacements`` samples.

Seeds: configuration c uses the packing seed ``SeedSequence(seed, spawn_key=(c, 0))`` (its first
32-bit word, an int, so it is stored in the packing's metadata) and replacement draw r the seed
``SeedSequence(seed, spawn_key=(c, 1, r))``: adding configurations or draws keeps the earlier
ones unchanged, and every task is reproducible on its own.

The unit of work is :func:`run_config` (a pure function of ``(config_index, params, seed)``
returning plain row dicts), so a sweep layer can map it over workers; :func:`reproduce` is the
local driver that also writes the CSV tables, figures, GSD snapshots and ``report.md``.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ._validate import check_int, check_real
from ._version import __version__
from .analysis.clusters import Clusters, check_rc
from .analysis.percolation import NewmanZiff, default_alphas
from .analysis.proxy import RigidClusters
from .io.atomic import atomic_write
from .io.gsd import read_packing, write_packing
from .mixture import (
    FRACTIONS,
    Gaussian,
    Mixture,
    Species,
    check_alpha,
    check_fraction_kind,
    coated_mask,
    get_mixture,
    replacement_order,
)
from .neighbors import pairs
from .packing import Packing
from .rigidity_study import rigidity_rows, split_rows

CSV_COLUMNS = ("alpha", "n_samples", "beta_c_mean", "beta_c_std", "z_cluster_mean",
               "z_cluster_std", "beta_r_mean", "beta_r_std", "wrap_c_fraction", "wrap_r_fraction")
SAMPLE_COLUMNS = ("rc", "config", "replacement", "alpha", "n", "n_coated", "beta_c", "z_cluster",
                  "dimension_c", "wrap_c", "num_clusters", "beta_r", "dimension_r", "wrap_r",
                  "num_rigid", "num_rigid_clusters")
VIEW_ALPHAS_CLUSTERS = (0.2, 0.3)
VIEW_ALPHAS_RIGID = (0.5, 0.6)
#: the paper's numbers (Fujio et al., text and figures 4c, 5c)
PAPER = {
    "beta_c_jump_alpha": 0.3,
    "z_cluster_at_0.3": 2.77,
    "beta_r_at_0.5": 0.0,
    "beta_r_at_0.6": 0.3,
}
DEFAULT_N = 10000
PLACEMENTS = ("auto", "replace", "draw")
PEBBLE_KINDS = ("central", "frictional")
#: extra sample columns outside the legacy study: the fraction basis of ``alpha`` and the
#: realised coated fractions of the sample in all three bases
FRACTION_SAMPLE_COLUMNS = ("fraction", "alpha_number", "alpha_volume", "alpha_mass")
#: the paper's experimental thresholds, in coated mass fraction (Fujio et al.)
PAPER_EXPERIMENT = {"shape_kept_from": (0.3, 0.5), "youngs_modulus_jump": (0.5, 0.6)}
#: levels defining the thresholds of the report
BETA_C_LEVEL = 0.5
BETA_R_LEVEL = 0.15


def study_mixture(params) -> Mixture:
    """The :class:`gelgrain.mixture.Mixture` of a study; ``"equal"`` uses the study's
    ``polydispersity`` as the Gaussian's CV (so it is the paper protocol's distribution)."""
    if params.mixture == "equal":
        g = Gaussian(1.0, params.polydispersity, 2.5)
        m = get_mixture("equal")
        return Mixture("equal", Species(m.uncoated.name, 1.0, g),
                       Species(m.coated.name, 1.0, g), m.description)
    return get_mixture(params.mixture)


@dataclass
class StudyParams:
    """Parameters of the study (all plain values, JSON/TOML friendly).

    Attributes:
        n (int): grains per packing.
        n_configs (int): independent packings.
        n_replacements (int): replacement draws per packing.
        alphas (list[float]): coated number fractions [dimensionless].
        rcs (list[float]): contact factors r_c [dimensionless]; the first is the primary one
            (``percolation.csv``, snapshots, 3D views).
        threshold (int): rigid-grain threshold (coated contacts).
        polydispersity (float): std/mean of the Gaussian diameters.
        phi0 (float): initial packing fraction of the paper protocol.
        energy_tol (float): the protocol's target total energy [energy].
        mixture (str): ``"equal"`` (the paper's simulation, default), ``"experiment"`` (the
            paper's two sands) or a TOML file (see :mod:`gelgrain.mixture`).
        fraction (str): basis of ``alphas``: ``"number"`` (default), ``"volume"`` or ``"mass"``.
        placement (str): ``"replace"`` (coated grains replace grains of a packed configuration,
            the paper's protocol; only for equal size distributions), ``"draw"`` (species drawn
            before packing: one packing per alpha, config and draw) or ``"auto"`` (replace for
            equal sizes, draw otherwise).
        pebble (list[str]): pebble games (``"central"``, ``"frictional"``) to play on the
            coated network of every sample at the primary r_c (default none).
        rigidity (bool): run the rigidity study (:mod:`gelgrain.rigidity_study`:
            ``rigidity.csv``, ``rigidity.png``, a report section) on a subset of the samples
            (default True).
        rigidity_draws (int): replacement draws of each packing in the rigidity study
            (the first ones; default 1).
        rigidity_configs (int | None): packings (configurations) in the rigidity study, the
            first ones (None: all).
        rigidity_alphas (list[float] | None): alphas of the rigidity study, a subset of
            ``alphas`` [dimensionless] (None: all of them).
        rigidity_k_att (float): well stiffness of the relaxation with attraction
            [energy/length^2] (default 0.1, as :class:`gelgrain.potentials.Harmonic`).
        rigidity_ftol (float): FIRE force tolerance of that relaxation [energy/length].
        rigidity_max_steps (int): FIRE step cap of that relaxation.
    """

    n: int = DEFAULT_N
    n_configs: int = 3
    n_replacements: int = 5
    alphas: list = field(default_factory=lambda: default_alphas().tolist())
    rcs: list = field(default_factory=lambda: [1.05, 1.02, 1.10])
    threshold: int = 6
    polydispersity: float = 0.2
    phi0: float = 0.645
    energy_tol: float = 1e-3
    mixture: str = "equal"
    fraction: str = "number"
    placement: str = "auto"
    pebble: list = field(default_factory=list)
    rigidity: bool = True
    rigidity_draws: int = 1
    rigidity_configs: int | None = None
    rigidity_alphas: list | None = None
    rigidity_k_att: float = 0.1
    rigidity_ftol: float = 1e-6
    rigidity_max_steps: int = 10000

    def __post_init__(self):
        self.n = check_int(self.n, "n", low=2)
        self.n_configs = check_int(self.n_configs, "n_configs", low=1)
        self.n_replacements = check_int(self.n_replacements, "n_replacements", low=1)
        a = [check_alpha(float(v), "alphas") for v in np.atleast_1d(self.alphas)]
        if not a:
            raise ValueError("alphas: empty; expected at least one coated fraction in [0, 1]")
        self.alphas = [round(v, 10) for v in a]
        r = [check_rc(float(v)) for v in np.atleast_1d(self.rcs)]
        if not r:
            raise ValueError("rcs: empty; expected at least one contact factor >= 1")
        self.rcs = r
        self.threshold = check_int(self.threshold, "threshold", low=0)
        self.fraction = check_fraction_kind(self.fraction, "fraction")
        self.mixture = str(self.mixture)
        mix = study_mixture(self)
        if self.placement not in PLACEMENTS:
            raise ValueError(f"placement: got {self.placement!r}; expected one of {PLACEMENTS}")
        if self.placement == "replace" and not mix.equal_sizes:
            raise ValueError(f"placement: 'replace' needs equal size distributions, but mixture "
                             f"{mix.name!r} has different ones; use 'draw' or 'auto'")
        self.pebble = [str(k) for k in np.atleast_1d(self.pebble)] if self.pebble else []
        for k in self.pebble:
            if k not in PEBBLE_KINDS:
                raise ValueError(f"pebble: got {k!r}; expected some of {PEBBLE_KINDS}")
        if not isinstance(self.rigidity, (bool, np.bool_)):
            raise TypeError(f"rigidity: got {self.rigidity!r}; expected True or False")
        self.rigidity = bool(self.rigidity)
        self.rigidity_draws = check_int(self.rigidity_draws, "rigidity_draws", low=1,
                                        high=self.n_replacements)
        if self.rigidity_configs is not None:
            self.rigidity_configs = check_int(self.rigidity_configs, "rigidity_configs", low=1)
        if self.rigidity_alphas is not None:
            ra = [round(check_alpha(float(v), "rigidity_alphas"), 10)
                  for v in np.atleast_1d(self.rigidity_alphas)]
            bad = [v for v in ra if not any(math.isclose(v, a) for a in self.alphas)]
            if bad or not ra:
                raise ValueError(f"rigidity_alphas: {bad or ra} not in alphas {self.alphas}; "
                                 "expected a non-empty subset of the study's alphas")
            self.rigidity_alphas = ra
        self.rigidity_k_att = check_real(self.rigidity_k_att, "rigidity_k_att", low=0.0)
        self.rigidity_ftol = check_real(self.rigidity_ftol, "rigidity_ftol", low=0.0,
                                        low_open=True)
        self.rigidity_max_steps = check_int(self.rigidity_max_steps, "rigidity_max_steps",
                                            low=0)

    def rigidity_config_count(self) -> int:
        """Number of packings in the rigidity study."""
        return (self.n_configs if self.rigidity_configs is None
                else min(self.rigidity_configs, self.n_configs))

    def rigidity_grid(self) -> list[float]:
        """The alphas of the rigidity study (empty when ``rigidity`` is off)."""
        if not self.rigidity:
            return []
        if self.rigidity_alphas is None:
            return list(self.alphas)
        return [a for a in self.alphas if any(math.isclose(a, v) for v in self.rigidity_alphas)]

    @property
    def drawn(self) -> bool:
        """True if species are drawn before packing (see ``placement``)."""
        return self.placement == "draw" or (self.placement == "auto"
                                            and not study_mixture(self).equal_sizes)

    @property
    def legacy(self) -> bool:
        """True for the paper's study as before (equal mixture, number fractions, replacement,
        no pebble game): the outputs then have exactly the columns of :data:`CSV_COLUMNS`."""
        return (self.mixture == "equal" and self.fraction == "number" and not self.drawn
                and not self.pebble)

    @classmethod
    def from_dict(cls, d) -> StudyParams:
        """Build from a dict (unknown keys are an error)."""
        if isinstance(d, StudyParams):
            return d
        known = set(cls.__dataclass_fields__)
        bad = set(d) - known
        if bad:
            raise ValueError(f"study parameters: unknown key(s) {sorted(bad)}; expected "
                             f"{sorted(known)}")
        return cls(**d)

    def to_dict(self) -> dict:
        """Plain dict of the parameters."""
        return asdict(self)

    def protocol_kwargs(self) -> dict:
        """Keyword arguments for :func:`gelgrain.protocols.paper_protocol`."""
        return {"polydispersity": self.polydispersity, "phi0": self.phi0,
                "energy_tol": self.energy_tol}


def packing_seed(seed: int, config_index: int) -> int:
    """Integer seed of the packing of configuration ``config_index``."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(config_index), 0))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def replacement_seed(seed: int, config_index: int, replacement: int) -> np.random.SeedSequence:
    """Seed of replacement draw ``replacement`` of configuration ``config_index``."""
    return np.random.SeedSequence(int(seed), spawn_key=(int(config_index), 1, int(replacement)))


def packing_path(directory, params: StudyParams, seed: int, config_index: int) -> Path:
    """File name encoding the packing's parameters."""
    return Path(directory) / (f"packing_n{params.n}_p{params.polydispersity:g}_phi{params.phi0:g}"
                              f"_e{params.energy_tol:g}_seed{seed}_c{config_index}.gsd")


def expected_protocol_parameters(params: StudyParams) -> dict:
    """The ``parameters`` that :func:`paper_protocol` records for this study (its current
    defaults, e.g. the FIRE variant, plus the study's own values)."""
    import inspect

    from .protocols import paper_protocol

    exp = {k: v.default for k, v in inspect.signature(paper_protocol).parameters.items()
           if v.default is not inspect.Parameter.empty
           and isinstance(v.default, (int, float, str))}
    exp.update(params.protocol_kwargs())
    exp["n"] = params.n
    return exp


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b)
    return a == b


def _packing_matches(p: Packing, params: StudyParams, pseed: int) -> bool:
    """True if ``p`` was made by the paper protocol with this study's parameters and seed."""
    m = p.metadata
    pp = m.get("parameters", {})
    if m.get("protocol") != "paper" or p.n != params.n or m.get("seed") != pseed:
        return False
    exp = expected_protocol_parameters(params)
    return all(k in pp and _same(pp[k], exp[k]) for k in ("n", *params.protocol_kwargs())) and all(
        _same(pp[k], v) for k, v in exp.items() if k in pp)


def get_packing(config_index: int, params, seed: int, packing_dir=None) -> tuple[Packing, bool]:
    """The packing of one configuration: reused from ``packing_dir`` when a file with matching
    parameters and seed is there, otherwise generated (and written there).

    Returns:
        (packing, reused)

    Raises:
        ValueError: the file exists but is not a readable GSD file.
    """
    from .protocols import paper_protocol

    params = StudyParams.from_dict(params)
    pseed = packing_seed(seed, config_index)
    if params.mixture != "equal":  # a custom mixture with equal sizes: its own distribution
        md = study_mixture(params).draw(params.n, 0.0, size_seed=pseed,
                                        order=np.arange(params.n))
        p = paper_protocol(seed=pseed, phi0=params.phi0, energy_tol=params.energy_tol,
                           diameters_in=md.diameters)
        p.metadata["study"] = {"seed": int(seed), "config": int(config_index)}
        return p, False
    path = None
    if packing_dir is not None:
        path = packing_path(packing_dir, params, seed, config_index)
        if path.exists():
            try:
                p = read_packing(path)
            except ValueError as exc:
                raise ValueError(f"{path}: cannot reuse this packing ({exc}); delete the file "
                                 "or choose another --out") from exc
            if _packing_matches(p, params, pseed):
                return p, True
            warnings.warn(f"{path}: metadata does not match the study parameters; "
                          "regenerating it", stacklevel=2)
    p = paper_protocol(params.n, seed=pseed, **params.protocol_kwargs())
    p.metadata["study"] = {"seed": int(seed), "config": int(config_index)}
    if path is not None:
        write_packing(path, p)
    return p, False


def _sample_rows(packing: Packing, order, config_index: int, replacement: int,
                 params: StudyParams, grid, mix: Mixture, pr) -> list[dict]:
    """Rows of one draw: Newman-Ziff observables at each grid alpha (basis ``params.fraction``,
    converted to the number fraction that sets the coated count) for every r_c."""
    legacy = params.legacy
    grid = list(grid)
    x = [float(v) for v in np.atleast_1d(mix.convert(np.asarray(grid, float), params.fraction,
                                                     "number"))]
    extra = [{} for _ in grid]
    if not legacy:
        for s, xv in enumerate(x):
            mask = coated_mask(packing.n, xv, order=order)
            real = mix.realised(packing.diameters, mask)
            extra[s] = {"fraction": params.fraction, **{f"alpha_{k}": real[k] for k in FRACTIONS}}
            if params.pebble:
                from .analysis.rigidity import PebbleGame
                from .mixture import coat

                mixed = coat(packing, xv, order=order)
                for kind in params.pebble:
                    try:
                        g = PebbleGame(kind, params.rcs[0]).compute(mixed)
                        extra[s][f"beta_p_{kind}"] = float(g.beta_r)
                    except IndexError:  # PebbleGame fails when its largest cluster has no
                        # internal bond (seen in the frictional game); the sample is left out
                        # of the pebble means (NaN in samples.csv)
                        extra[s][f"beta_p_{kind}"] = float("nan")
    rows = []
    for rc in params.rcs:
        nz = NewmanZiff(rc, params.threshold, x).compute(packing, order=order, neighbors=pr)
        cols = (nz.n_coated, nz.beta_c, nz.z_cluster, nz.dimension_c, nz.wrap_c,
                nz.num_clusters, nz.beta_r, nz.dimension_r, nz.wrap_r, nz.num_rigid,
                nz.num_rigid_clusters)
        for s, a in enumerate(grid):
            (k, bc, z, dc, wc, ncl, br, dr, wr, nrig, nrc) = (c[s] for c in cols)
            row = {"rc": rc, "config": int(config_index), "replacement": replacement,
                   "alpha": a, "n": packing.n, "n_coated": int(k),
                   "beta_c": float(bc), "z_cluster": float(z), "dimension_c": int(dc),
                   "wrap_c": bool(wc), "num_clusters": int(ncl), "beta_r": float(br),
                   "dimension_r": int(dr), "wrap_r": bool(wr), "num_rigid": int(nrig),
                   "num_rigid_clusters": int(nrc)}
            row.update(extra[s])
            if rc != params.rcs[0]:
                row.update({f"beta_p_{kind}": float("nan") for kind in params.pebble})
            rows.append(row)
    return rows


def sample_columns(params: StudyParams) -> tuple:
    """Columns of ``samples.csv``: :data:`SAMPLE_COLUMNS`, plus the fraction columns and the
    pebble-game order parameters outside the legacy study."""
    if params.legacy:
        return SAMPLE_COLUMNS
    return (*SAMPLE_COLUMNS, *FRACTION_SAMPLE_COLUMNS,
            *(f"beta_p_{k}" for k in params.pebble))


def table_columns(params: StudyParams) -> tuple:
    """Columns of ``percolation.csv``: exactly :data:`CSV_COLUMNS` for the legacy study;
    otherwise ``fraction`` (the basis of ``alpha``), :data:`CSV_COLUMNS`, the mean realised
    fractions ``alpha_number_mean``, ``alpha_volume_mean``, ``alpha_mass_mean`` and, per
    pebble game, ``beta_p_<kind>_mean`` / ``_std``."""
    if params.legacy:
        return CSV_COLUMNS
    cols = ["fraction", *CSV_COLUMNS, *(f"alpha_{k}_mean" for k in FRACTIONS)]
    for k in params.pebble:
        cols += [f"beta_p_{k}_mean", f"beta_p_{k}_std"]
    return tuple(cols)


def analyze_packing(packing: Packing, config_index: int, params, seed: int) -> list[dict]:
    """Rows (one per r_c, draw and alpha) of the Newman-Ziff observables of one packing
    (replacement after packing)."""
    params = StudyParams.from_dict(params)
    mix = study_mixture(params)
    pr = pairs(packing, factor=max(params.rcs))
    rows = []
    rig_alphas = params.rigidity_grid()
    for r in range(params.n_replacements):
        order = replacement_order(packing.n, replacement_seed(seed, config_index, r))
        rows.extend(_sample_rows(packing, order, config_index, r, params, params.alphas, mix,
                                 pr))
        if rig_alphas and r < params.rigidity_draws and \
                config_index < params.rigidity_config_count():
            rows.extend(rigidity_rows(packing, order, config_index, r, rig_alphas, params, mix))
    return rows


def drawn_packing(config_index: int, replacement: int, alpha: float, params, seed: int):
    """The packing of one sample with species drawn before packing.

    The coated grains are the first round(x N) of the draw's replacement order (x: number
    fraction of ``alpha``, basis ``params.fraction``), sizes come from
    :meth:`gelgrain.mixture.Mixture.draw` with the configuration's packing seed, and the
    packing is made by :func:`gelgrain.protocols.paper_protocol` from those diameters and the
    same seed (equal sizes: exactly the packing of the replacement study).

    Returns:
        (packing, order, draw)
    """
    from .protocols import paper_protocol

    params = StudyParams.from_dict(params)
    mix = study_mixture(params)
    pseed = packing_seed(seed, config_index)
    order = replacement_order(params.n, replacement_seed(seed, config_index, replacement))
    md = mix.draw(params.n, alpha, params.fraction, size_seed=pseed, order=order)
    p = paper_protocol(seed=pseed, phi0=params.phi0, energy_tol=params.energy_tol,
                       diameters_in=md.diameters, typeid=md.typeid, types=md.types)
    p.metadata["study"] = {"seed": int(seed), "config": int(config_index),
                           "replacement": int(replacement)}
    p.metadata["mixture"] = {"name": mix.name, "fraction": params.fraction, "alpha": alpha,
                             "n_coated": md.n_coated, "target": md.target,
                             "realised": md.realised, "size_scale": md.scale}
    return p, order, md


def run_drawn_config(config_index: int, params, seed: int, progress=None,
                     keep_alphas=()) -> tuple[list[dict], dict]:
    """All samples of one configuration with species drawn before packing.

    Returns:
        (rows, kept) where kept maps (replacement, alpha) -> (packing, order) for the alphas
        in ``keep_alphas`` (snapshots).
    """
    params = StudyParams.from_dict(params)
    mix = study_mixture(params)
    rows, kept = [], {}
    for r in range(params.n_replacements):
        for a in params.alphas:
            p, order, _ = drawn_packing(config_index, r, a, params, seed)
            pr = pairs(p, factor=max(params.rcs))
            rows.extend(_sample_rows(p, order, config_index, r, params, [a], mix, pr))
            if (r < params.rigidity_draws and config_index < params.rigidity_config_count()
                    and any(math.isclose(a, v) for v in params.rigidity_grid())):
                rows.extend(rigidity_rows(p, order, config_index, r, [a], params, mix))
            if any(math.isclose(a, k) for k in keep_alphas):
                kept[(r, a)] = (p, order)
            if progress is not None:
                progress()
    return rows, kept


def run_config(config_index: int, params, seed: int, packing_dir=None) -> list[dict]:
    """One task of the study: get (or make) packing ``config_index`` and analyse it.

    Args:
        config_index (int): configuration number, >= 0.
        params (StudyParams | dict): study parameters.
        seed (int): root seed of the study.
        packing_dir: directory for reusing/writing packings (None: always generate, write none).

    Returns:
        list of row dicts: the percolation samples (keys of :data:`SAMPLE_COLUMNS`) and, when
        ``params.rigidity``, the rigidity samples (tagged ``"table": "rigidity"``, keys of
        :data:`gelgrain.rigidity_study.SAMPLE_COLUMNS`; :func:`gelgrain.rigidity_study.split_rows`
        separates them).
    """
    config_index = check_int(config_index, "config_index", low=0)
    params = StudyParams.from_dict(params)
    if params.drawn:
        return run_drawn_config(config_index, params, seed)[0]
    p, _ = get_packing(config_index, params, seed, packing_dir)
    return analyze_packing(p, config_index, params, seed)


def _std(v):
    v = np.asarray(v, dtype=float)
    return float(v.std(ddof=1)) if v.size > 1 else 0.0


def aggregate(rows, rc: float, alphas) -> list[dict]:
    """Mean and standard deviation (ddof = 1) over samples, one dict per alpha (CSV_COLUMNS)."""
    out = []
    for a in alphas:
        sel = [r for r in rows if math.isclose(r["rc"], rc) and math.isclose(r["alpha"], a)]
        if not sel:
            continue
        bc = [r["beta_c"] for r in sel]
        z = [r["z_cluster"] for r in sel]
        br = [r["beta_r"] for r in sel]
        out.append({
            "alpha": a, "n_samples": len(sel),
            "beta_c_mean": float(np.mean(bc)), "beta_c_std": _std(bc),
            "z_cluster_mean": float(np.mean(z)), "z_cluster_std": _std(z),
            "beta_r_mean": float(np.mean(br)), "beta_r_std": _std(br),
            "wrap_c_fraction": float(np.mean([r["wrap_c"] for r in sel])),
            "wrap_r_fraction": float(np.mean([r["wrap_r"] for r in sel])),
        })
    return out


def aggregate_study(rows, rc: float, params: StudyParams) -> list[dict]:
    """:func:`aggregate` plus, outside the legacy study, the fraction basis, the mean realised
    fractions and the pebble-game order parameters (columns :func:`table_columns`)."""
    out = aggregate(rows, rc, params.alphas)
    if params.legacy:
        return out
    for t in out:
        sel = [r for r in rows if math.isclose(r["rc"], rc) and math.isclose(r["alpha"],
                                                                          t["alpha"])]
        t["fraction"] = params.fraction
        for k in FRACTIONS:
            t[f"alpha_{k}_mean"] = float(np.mean([r[f"alpha_{k}"] for r in sel]))
        for k in params.pebble:
            v = np.array([r[f"beta_p_{k}"] for r in sel], float)
            v = v[np.isfinite(v)]
            t[f"beta_p_{k}_mean"] = float(v.mean()) if v.size else float("nan")
            t[f"beta_p_{k}_std"] = _std(v) if v.size else float("nan")
            t[f"beta_p_{k}_n"] = int(v.size)
    return out


def thresholds(table, params: StudyParams, mix: Mixture | None = None) -> dict:
    """Thresholds of one aggregated table, in the table's basis and in mass fraction.

    connectivity: alpha where beta_c crosses :data:`BETA_C_LEVEL`; rigid_proxy (and
    pebble_<kind>): where beta_r (beta_p) crosses :data:`BETA_R_LEVEL` (linear interpolation,
    None if never). Mass fractions use the study's mixture.
    """
    mix = study_mixture(params) if mix is None else mix
    a = [r["alpha"] for r in table]
    found = {"connectivity": crossing(a, [r["beta_c_mean"] for r in table], BETA_C_LEVEL),
             "rigid_proxy": crossing(a, [r["beta_r_mean"] for r in table], BETA_R_LEVEL)}
    for k in params.pebble:
        key = f"beta_p_{k}_mean"
        if table and key in table[0]:
            ok = [(r["alpha"], r[key]) for r in table if np.isfinite(r[key])]
            found[f"pebble_{k}"] = crossing([u for u, _ in ok], [v for _, v in ok],
                                            BETA_R_LEVEL) if ok else None
    out = {}
    for name, v in found.items():
        out[name] = {params.fraction: v, "mass": None if v is None else
                     mix.convert(v, params.fraction, "mass"),
                     "number": None if v is None else mix.convert(v, params.fraction, "number")}
    return out


def write_csv(path, rows, columns) -> None:
    """Write ``rows`` (dicts) with exactly ``columns`` atomically."""
    with atomic_write(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns), extrasaction="ignore",
                           lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def crossing(alphas, values, level: float):
    """First alpha where ``values`` reaches ``level`` (linear interpolation; None if never).

    NaN values are holes of the grid: leading ones are skipped, and a crossing right after a
    hole cannot be located (None)."""
    a = np.asarray(alphas, float)
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return None
    k0 = int(np.argmax(ok))
    for k in range(k0, len(a)):
        if ok[k] and v[k] >= level:
            if k == k0:
                return float(a[k])
            if not ok[k - 1]:
                return None
            return float(a[k - 1] + (level - v[k - 1]) * (a[k] - a[k - 1]) / (v[k] - v[k - 1]))
    return None


def _rc_tag(rc: float) -> str:
    return f"{rc:.2f}"


def write_snapshots(packing: Packing, params, seed: int, out, config_index: int = 0,
                    replacement: int = 0, cases=None) -> list[dict]:
    """GSD snapshots and 3D views at the figure alphas for the primary r_c.

    ``cases``: optional list of (alpha, packing, order) to show instead (species drawn before
    packing: one packing per alpha); alpha is in the basis ``params.fraction``.

    Files: ``snapshot_alpha{a}.gsd`` (per-particle ``coated``, ``cluster_id``, ``rigid`` and
    ``rigid_cluster_id`` in ``log/particles``), ``clusters_alpha{a}.png`` for alpha in 0.2, 0.3
    and ``rigid_alpha{a}.png`` for 0.5, 0.6.
    """
    from . import plot
    from .mixture import coat

    params = StudyParams.from_dict(params)
    out = Path(out)
    rc = params.rcs[0]
    mix = study_mixture(params)
    if cases is None:
        order = replacement_order(packing.n, replacement_seed(seed, config_index, replacement))
        cases = [(a, packing, order)
                 for a in sorted(set(VIEW_ALPHAS_CLUSTERS) | set(VIEW_ALPHAS_RIGID))]
    xlab = "alpha" if params.legacy else f"alpha_{params.fraction}"
    info = []
    for a, packing, order in cases:
        pr = pairs(packing, factor=rc)
        x = mix.convert(a, params.fraction, "number")
        mixed = coat(packing, x, order=order)
        mixed.metadata["mixture"]["seed"] = {"study_seed": int(seed), "config": config_index,
                                             "replacement": replacement}
        mask = coated_mask(packing.n, x, order=order)
        cl = Clusters(rc).compute(mixed, mask, pr)
        rg = RigidClusters(rc, params.threshold).compute(mixed, mask, pr)
        mixed.metadata["analysis"] = {"rc": rc, "threshold": params.threshold,
                                      "beta_c": cl.beta_c, "z_cluster": cl.z_largest,
                                      "beta_r": rg.beta_r, "gelgrain_version": __version__}
        tag = f"{a:.2f}"
        write_packing(out / f"snapshot_alpha{tag}.gsd", mixed,
                      extra={"coated": mask.astype(np.uint8),
                             "cluster_id": cl.cluster_idx.astype(np.int32),
                             "rigid": rg.rigid.astype(np.uint8),
                             "rigid_cluster_id": rg.cluster_idx.astype(np.int32)})
        figs = []
        if any(math.isclose(a, v) for v in VIEW_ALPHAS_CLUSTERS):
            ax = plot.clusters_3d(mixed, cl.cluster_idx, title=(
                f"coated clusters, {xlab} = {a:.2f}, beta_c = {cl.beta_c:.2f} (N = {packing.n})"))
            name = f"clusters_alpha{tag}.png"
            plot.save(ax, out / name)
            figs.append(name)
        if any(math.isclose(a, v) for v in VIEW_ALPHAS_RIGID):
            ax = plot.clusters_3d(mixed, rg.cluster_idx, cmap="plasma", title=(
                f"rigid clusters, {xlab} = {a:.2f}, beta_r = {rg.beta_r:.2f} (N = {packing.n})"))
            name = f"rigid_alpha{tag}.png"
            plot.save(ax, out / name)
            figs.append(name)
        info.append({"alpha": a, "beta_c": cl.beta_c, "z_cluster": cl.z_largest,
                     "dimension_c": cl.largest_dimension, "beta_r": rg.beta_r,
                     "dimension_r": rg.largest_dimension, "num_rigid": rg.num_rigid,
                     "gsd": f"snapshot_alpha{tag}.gsd", "figures": figs})
    return info


def _figures(tables: dict, params: StudyParams, out: Path) -> None:
    from . import plot

    for key, ylabel, fname, paper in (
        ("beta_c", r"$\beta_c = N_c^{max} / N\alpha$", "beta_c.png", None),
        ("beta_r", r"$\beta_r = N_r^{max} / N\alpha$", "beta_r.png",
         [(0.5, PAPER["beta_r_at_0.5"], "paper ~0"), (0.6, PAPER["beta_r_at_0.6"], "paper 0.3")]),
    ):
        ax = None
        for j, rc in enumerate(params.rcs):
            t = tables[rc]
            kw = {} if j == 0 else {"alpha": 0.6, "ms": 3, "lw": 0.8}
            ax = plot.order_parameter([r["alpha"] for r in t], [r[f"{key}_mean"] for r in t],
                                      [r[f"{key}_std"] for r in t], ax=ax,
                                      label=f"r_c = {rc:.2f}", ylabel=ylabel,
                                      paper=paper if j == len(params.rcs) - 1 else None, **kw)
        if key == "beta_c":
            ax.axvline(PAPER["beta_c_jump_alpha"], color="k", ls=":", lw=0.8)
            ax.annotate("paper: jump at 0.3", (PAPER["beta_c_jump_alpha"], 0.05), fontsize=7,
                        xytext=(4, 0), textcoords="offset points")
        if not params.legacy:
            _fraction_axis(ax, params)
        n_s = params.n_configs * params.n_replacements
        ax.set_title(f"N = {params.n}, {params.n_configs} packings x {params.n_replacements} "
                     f"draws ({n_s} samples)", fontsize=8)
        plot.save(ax, out / fname)


def _fraction_axis(ax, params: StudyParams) -> None:
    """Label the x axis with the fraction basis; in mass fraction shade the paper's
    experimental windows (shape kept from 0.3-0.5, Young's modulus jump 0.5-0.6)."""
    sym = {"number": "n", "volume": "v", "mass": "m"}[params.fraction]
    ax.set_xlabel(f"coated {params.fraction} fraction $\\alpha_{sym}$ (mixture "
                  f"{params.mixture})")
    if params.fraction == "mass":
        lo, hi = PAPER_EXPERIMENT["shape_kept_from"]
        ax.axvspan(lo, hi, color="tab:green", alpha=0.08, label="exp.: shape kept from")
        lo, hi = PAPER_EXPERIMENT["youngs_modulus_jump"]
        ax.axvspan(lo, hi, color="tab:red", alpha=0.08, label="exp.: E jump")
        ax.legend(fontsize=7, loc="lower right")


def _pebble_figure(tables, params: StudyParams, out: Path) -> None:
    from . import plot

    t = tables[params.rcs[0]]
    ax = None
    for k in params.pebble:
        ax = plot.order_parameter([r["alpha"] for r in t], [r[f"beta_p_{k}_mean"] for r in t],
                                  [r[f"beta_p_{k}_std"] for r in t], ax=ax,
                                  label=f"{k} pebble game", ylabel=r"$\beta_p$ (largest rigid "
                                  r"cluster / $N_c$)")
    _fraction_axis(ax, params)
    ax.set_title(f"pebble-game rigidity, r_c = {params.rcs[0]:.2f}, N = {params.n}",
                 fontsize=8)
    plot.save(ax, out / "beta_p.png")


def _value_at(table, alpha, key):
    for r in table:
        if math.isclose(r["alpha"], alpha):
            return r[f"{key}_mean"], r[f"{key}_std"]
    return None


def _fmt(v):
    if v is None:
        return "n/a"
    if isinstance(v, tuple):
        return f"{v[0]:.3f} ± {v[1]:.3f}"
    return f"{v:.3f}"


def _mixture_sections(params: StudyParams, mix: Mixture, meta: dict) -> list[str]:
    """Report lines outside the legacy study: the mixture, the fraction basis, and the
    thresholds in mass fraction beside the paper's experimental ones and the equal-size
    model's."""
    L = ["## Mixture and fraction\n", mix.describe(), ""]
    how = ("species drawn before packing (one packing per alpha, configuration and draw; the "
           "coated count is round(x N) with x the number fraction of the target alpha)"
           if params.drawn else "coated grains replace grains of a packed configuration")
    L.append(f"alpha is the coated **{params.fraction} fraction** (column `alpha`; the column "
             "`fraction` says which). Placement: " + how + ". `alpha_number_mean`, "
             "`alpha_volume_mean`, `alpha_mass_mean`: mean realised fractions of the samples "
             "(number: coated count / N; volume: sum d^3; mass: sum rho d^3). The 'paper vs "
             "this run' table below reads its alpha in this basis too.\n")
    th = meta["thresholds"]
    eq = meta.get("equal_model", {}).get("thresholds", {})
    L.append("## Thresholds in coated mass fraction\n")
    L.append(f"Connectivity jump: alpha where beta_c crosses {BETA_C_LEVEL}; rigid onsets: "
             f"where beta_r (proxy, >= {params.threshold} coated contacts) or the pebble game's "
             f"largest rigid cluster / N_c crosses {BETA_R_LEVEL}; linear interpolation on the "
             f"alpha grid, r_c = {params.rcs[0]}. Equal-size model: the paper's simulation "
             "(one Gaussian, equal densities, so its number fraction is its mass fraction), "
             "same N, configurations, draws and seed (`equal_model.csv`).\n")
    L.append(f"| threshold | this mixture ({mix.name}), mass fraction | same, number fraction "
             "| equal-size model | paper experiment (mass fraction) |")
    L.append("|---|---|---|---|---|")
    paper = {"connectivity": "shape kept from 0.3-0.5",
             "rigid_proxy": "Young's modulus jump between 0.5 and 0.6"}
    for key in th:
        e = eq.get(key, {}).get("number") if eq else None
        L.append(f"| {key} | {_fmt(th[key]['mass'])} | {_fmt(th[key]['number'])} | "
                 f"{_fmt(e) if eq else 'n/a'} | "
                 f"{paper.get(key, paper['rigid_proxy'] if key.startswith('pebble') else '')} |")
    L.append("")
    return L


def write_report(path, tables, params: StudyParams, seed: int, meta: dict, snapshots) -> None:
    """``report.md``: parameters, the primary table, paper comparison, sensitivity, figures."""
    rc0 = params.rcs[0]
    t0 = tables[rc0]
    L = []
    L.append("# Percolation of coated grains: figures 4 and 5 of Fujio et al.\n")
    L.append(f"gelgrain {__version__}; command `{meta.get('command', 'gelgrain reproduce')}`; "
             f"seed {seed}; wall time {meta['wall_time_s']:.1f} s "
             f"(packings {meta['packing_time_s']:.1f} s, {meta['packings_reused']} of "
             f"{params.n_configs} reused from disk).\n")
    L.append(f"N = {params.n} grains per packing (the default N = {DEFAULT_N} is chosen so "
             "that the whole study runs in minutes on 2 cores; the paper does not state its N), "
             f"{params.n_configs} packings x {params.n_replacements} replacement draws = "
             f"{params.n_configs * params.n_replacements} samples per alpha (the paper: 3 "
             "configurations x 5 replacements). Packings: the paper's "
             "protocol (" + (f"diameters of the mixture {params.mixture!r}, see below"
                             if params.mixture != "equal" else
                             f"Gaussian diameters, polydispersity {params.polydispersity}")
             + f", overpacked "
             f"at phi = {params.phi0}, shrunk until E < {params.energy_tol}). Contacts: "
             f"r < r_c (d_i + d_j)/2, primary r_c = {rc0}; rigid grain: >= {params.threshold} "
             "coated contacts. Error bars and ± are sample standard deviations (ddof = 1). "
             "Every alpha of one draw comes from one Newman-Ziff pass (nested coated sets).\n")
    phis = meta.get("packing_phi", [])
    if phis:
        L.append("Packings: phi = " + ", ".join(f"{x:.4f}" for x in phis) + "; mean contact "
                 "number (overlaps) Z = " + ", ".join(f"{x:.3f}" for x in meta["packing_z"])
                 + ".\n")
    L.extend(meta.get("extra_sections", []))
    L.append("## Paper vs this run\n")
    L.append(f"| quantity | paper | this run (r_c = {rc0:.2f}) |")
    L.append("|---|---|---|")
    L.append(f"| beta_c at alpha 0.2 | small (scattered clusters) | "
             f"{_fmt(_value_at(t0, 0.2, 'beta_c'))} |")
    L.append(f"| beta_c at alpha 0.3 | jump (one percolating cluster) | "
             f"{_fmt(_value_at(t0, 0.3, 'beta_c'))} |")
    L.append(f"| beta_c at alpha 0.4 | near 1 | {_fmt(_value_at(t0, 0.4, 'beta_c'))} |")
    L.append(f"| alpha where beta_c crosses 0.5 | ~0.3 | "
             f"{_fmt(crossing([r['alpha'] for r in t0], [r['beta_c_mean'] for r in t0], 0.5))} |")
    L.append(f"| Z of the largest cluster at 0.3 | {PAPER['z_cluster_at_0.3']} | "
             f"{_fmt(_value_at(t0, 0.3, 'z_cluster'))} |")
    L.append(f"| beta_r at alpha 0.5 | ~0 | {_fmt(_value_at(t0, 0.5, 'beta_r'))} |")
    L.append(f"| beta_r at alpha 0.6 | ~0.3 | {_fmt(_value_at(t0, 0.6, 'beta_r'))} |")
    L.append("")
    if len(params.rcs) > 1:
        L.append("## Sensitivity to r_c\n")
        L.append("| r_c | beta_c(0.3) | alpha at beta_c = 0.5 | Z(0.3) | beta_r(0.5) | "
                 "beta_r(0.6) | alpha at beta_r = 0.15 |")
        L.append("|---|---|---|---|---|---|---|")
        for rc in params.rcs:
            t = tables[rc]
            a = [r["alpha"] for r in t]
            L.append(f"| {rc:.2f} | {_fmt(_value_at(t, 0.3, 'beta_c'))} | "
                     f"{_fmt(crossing(a, [r['beta_c_mean'] for r in t], 0.5))} | "
                     f"{_fmt(_value_at(t, 0.3, 'z_cluster'))} | "
                     f"{_fmt(_value_at(t, 0.5, 'beta_r'))} | "
                     f"{_fmt(_value_at(t, 0.6, 'beta_r'))} | "
                     f"{_fmt(crossing(a, [r['beta_r_mean'] for r in t], 0.15))} |")
        L.append("")
        L.append("Tables per r_c: " + ", ".join(f"`percolation_rc{_rc_tag(rc)}.csv`"
                                                for rc in params.rcs) + ".\n")
    cols = table_columns(params)
    L.append(f"## percolation.csv (r_c = {rc0})\n")
    L.append("| " + " | ".join(cols) + " |")
    L.append("|" + "---|" * len(cols))
    for r in t0:
        L.append("| " + " | ".join(
            f"{r[c]:.4g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    L.append("")
    L.append("wrap_c_fraction / wrap_r_fraction: fraction of samples whose largest (rigid) "
             "cluster wraps around the periodic box (exact, from union-find image offsets).\n")
    L.append("## Figures\n")
    L.append("![beta_c](beta_c.png)\n")
    L.append("![beta_r](beta_r.png)\n")
    if params.pebble:
        L.append("![beta_p](beta_p.png)\n")
    for s in snapshots:
        for f in s["figures"]:
            L.append(f"![{f}]({f})")
        L.append(f"alpha = {s['alpha']:.2f} (configuration 0, draw 0): beta_c = "
                 f"{s['beta_c']:.3f}, Z = {s['z_cluster']:.3f}, wrap rank {s['dimension_c']}; "
                 f"beta_r = {s['beta_r']:.3f}, wrap rank {s['dimension_r']}; "
                 f"snapshot `{s['gsd']}` (per-particle coated, cluster_id, rigid, "
                 "rigid_cluster_id for OVITO).\n")
    with atomic_write(path) as tmp:
        Path(tmp).write_text("\n".join(L) + "\n")


def sweep_task(task, params, packing_dir=None) -> list[dict]:
    """Adapter for :func:`gelgrain.sweep.run` (``call="task"``): configuration
    ``task.params["config"]`` of the study, seeded by the study's root seed (the sweep seed), so
    the rows are those of the in-process run whatever the worker count."""
    return run_config(task.params["config"], params, task.sweep_seed, packing_dir)


def _run_configs_on_sweep(params, seed: int, out: Path, packdir: Path, scheduler, workers,
                          progress: bool) -> tuple[list[dict], int]:
    """Run the per-configuration tasks through the sweep layer (Dask or serial) into the
    resumable store ``out/store``; returns the sample rows in configuration order and the
    number of configurations already finished in the store."""
    from functools import partial

    from . import sweep

    # the study's parameters are part of every task's identity (a store made with other
    # parameters, e.g. another N or rigidity subset, is never read as this study's); seeds come
    # from the configuration and the root seed only (run_config), so they do not change
    study = hashlib.sha256(json.dumps(params.to_dict(), sort_keys=True).encode()).hexdigest()
    grid = sweep.Grid({"config": list(range(params.n_configs)), "study": [study[:16]]},
                      parameters={"config": sweep.integer(0), "study": sweep.anything},
                      seed=seed, seed_keys=("config",))
    client = False if (workers == 0 and scheduler is None) else None
    res = sweep.run(partial(sweep_task, params=params.to_dict(), packing_dir=str(packdir)), grid,
                    store=out / "store", client=client, scheduler=scheduler,
                    n_workers=workers or None, call="task", progress=progress)
    if res.failures:
        f = res.failures[0]
        raise RuntimeError(f"{len(res.failures)} configuration task(s) failed; first: "
                           f"{getattr(f, 'params', '')}: {getattr(f, 'error', f)}")
    return [dict(r) for r in res.rows], res.n_skipped


def _rigidity_outputs(rig_rows, params: StudyParams, out: Path, meta: dict) -> list[str]:
    """Write ``rigidity.csv``, ``rigidity_samples.csv`` and ``rigidity.png``; record the
    thresholds in ``meta["rigidity"]``; return the report section."""
    from . import rigidity_study as rs

    table = rs.aggregate_rigidity(rig_rows, params)
    write_csv(out / "rigidity.csv", table, rs.TABLE_COLUMNS)
    write_csv(out / "rigidity_samples.csv", rig_rows, rs.SAMPLE_COLUMNS)
    th = rs.rigidity_thresholds(table)
    meta["rigidity_time_s"] = float(sum(r["time_s"] for r in rig_rows))
    meta["rigidity"] = {"thresholds": th, "table": table, "level": BETA_R_LEVEL,
                        "modulus_level": rs.MODULUS_LEVEL, "n_samples": len(rig_rows),
                        "time_s": meta["rigidity_time_s"]}
    _rigidity_figure(table, th, params, out)
    return rs.report_lines(table, th, params, meta)


def _rigidity_figure(table, th: dict, params: StudyParams, out: Path) -> None:
    from . import plot
    from . import rigidity_study as rs

    a = [r["alpha"] for r in table]
    names = {"beta_proxy": f"proxy (>= {params.threshold} coated contacts)",
             "beta_central": "central-force pebble game",
             "beta_frictional": "frictional pebble game",
             "G_network": "G, coated network", "E_network": "E, coated network",
             "G_relaxed": "G, relaxed with attraction", "E_relaxed": "E, relaxed with attraction"}
    crit = {names[q]: ([r[f"{q}_mean"] for r in table], [r[f"{q}_std"] for r in table],
                       th[q]) for q in rs.CRITERIA}
    relaxed = [r["fire_converged_fraction"] == 1.0 for r in table]
    mod = {names[q]: ([r[f"{q}_mean"] for r in table], [r[f"{q}_std"] for r in table],
                      th[q], relaxed if "relaxed" in q else None) for q in rs.MODULI}
    axes = plot.rigidity_summary(a, crit, mod, level=BETA_R_LEVEL,
                                 paper_alpha=PAPER_EXPERIMENT["youngs_modulus_jump"],
                                 xlabel=("coated number fraction $\\alpha$" if params.legacy
                                         else f"coated {params.fraction} fraction $\\alpha$"),
                                 title=f"N = {params.n}, r_c = {params.rcs[0]:.2f}, "
                                       f"{table[0]['n_samples'] if table else 0} sample(s) "
                                       "per alpha")
    plot.save(axes[0], out / "rigidity.png")


def reproduce(params=None, seed: int = 1, out="results", progress: bool = True,
              packing_files=None, command: str | None = None, scheduler: str | None = None,
              workers: int | None = None) -> dict:
    """Run the whole study and write every output under ``out``.

    Args:
        params (StudyParams | dict): study parameters (default :class:`StudyParams()`).
        seed (int): root seed.
        out: output directory.
        progress (bool): tqdm progress bars on stderr.
        packing_files: optional list of GSD packings to analyse instead of generating
            ``n_configs`` packings (then n_configs = len(packing_files)).
        command (str): the command line, recorded in the outputs.
        scheduler (str): run the configurations as tasks of :func:`gelgrain.sweep.run` on this
            Dask scheduler (``tcp://host:8786`` or a scheduler file); results go to the
            resumable store ``out/store`` (a re-run skips finished configurations).
        workers (int): run them through the sweep layer on a LocalCluster of this many worker
            processes (0: serially in this process, still through the store).

    Returns:
        dict: the metadata written to ``percolation.json`` plus ``tables`` (per r_c).
    """
    from tqdm.auto import tqdm

    t_start = time.perf_counter()
    params = StudyParams() if params is None else StudyParams.from_dict(params)
    seed = check_int(seed, "seed", low=0)
    if workers is not None:
        workers = check_int(workers, "workers", low=0)
    out = Path(out)
    packdir = out / "packings"
    given = []
    if packing_files:
        packing_files = [Path(f) for f in packing_files]
        for f in packing_files:
            if f.suffix.lower() != ".gsd":
                raise ValueError(f"packing file {str(f)!r}: expected a GSD file (.gsd)")
        given = [read_packing(f) for f in packing_files]
        params = StudyParams.from_dict({**params.to_dict(), "n_configs": len(given),
                                        "n": given[0].n})
    if given and params.drawn:
        raise ValueError(f"--packings: mixture {params.mixture!r} draws species before packing "
                         "(one packing per alpha); given packings cannot be used with it")
    out.mkdir(parents=True, exist_ok=True)  # the inputs are read: nothing is left on an error
    mix = study_mixture(params)
    rows: list[dict] = []
    packings = []
    kept: dict = {}
    reused = 0
    t_pack = 0.0
    if params.drawn:
        total = params.n_configs * params.n_replacements * len(params.alphas)
        bar = tqdm(total=total, desc="packings (species drawn before packing)", unit="packing",
                   disable=not progress)
        t0 = time.perf_counter()
        for c in range(params.n_configs):
            r_c, k_c = run_drawn_config(c, params, seed, progress=lambda: bar.update(1),
                                        keep_alphas=(VIEW_ALPHAS_CLUSTERS + VIEW_ALPHAS_RIGID)
                                        if c == 0 else ())
            rows.extend(r_c)
            kept.update(k_c)
        bar.close()
        t_pack = time.perf_counter() - t0
        packings = [kept[k][0] for k in sorted(kept)]
    elif (scheduler is not None or workers is not None) and not given:
        t0 = time.perf_counter()
        rows, reused = _run_configs_on_sweep(params, seed, out, packdir, scheduler, workers,
                                             progress)
        t_pack = time.perf_counter() - t0
        packings = [get_packing(0, params, seed, packdir)[0]]
    else:
        bar = tqdm(range(params.n_configs), desc="packings", unit="config",
                   disable=not progress)
        for c in bar:
            t0 = time.perf_counter()
            if given:
                p = given[c]
                was_reused = True
            else:
                bar.set_postfix_str(f"N = {params.n}")
                p, was_reused = get_packing(c, params, seed, packdir)
            reused += int(was_reused)
            t_pack += time.perf_counter() - t0
            packings.append(p)
            rows.extend(analyze_packing(p, c, params, seed))
    rows, rig_rows = split_rows(rows)
    tables = {rc: aggregate_study(rows, rc, params) for rc in params.rcs}
    cols = table_columns(params)
    write_csv(out / "percolation.csv", tables[params.rcs[0]], cols)
    if len(params.rcs) > 1:
        for rc in params.rcs:
            write_csv(out / f"percolation_rc{_rc_tag(rc)}.csv", tables[rc], cols)
    write_csv(out / "samples.csv", rows, sample_columns(params))
    _figures(tables, params, out)
    if params.pebble:
        _pebble_figure(tables, params, out)
    if params.drawn:
        cases = [(a, *kept[(r, a)]) for (r, a) in sorted(kept) if r == 0]
        snaps = write_snapshots(None, params, seed, out, cases=cases) if cases else []
    else:
        snaps = write_snapshots(packings[0], params, seed, out)
    meta = {
        "gelgrain_version": __version__, "seed": seed, "parameters": params.to_dict(),
        "command": command or "gelgrain reproduce", "packings_reused": reused,
        "packing_files": [str(f) for f in packing_files] if packing_files else (
            [] if params.drawn else
            [str(packing_path(packdir, params, seed, c)) for c in range(params.n_configs)]),
        "packing_seeds": None if packing_files else [packing_seed(seed, c)
                                                     for c in range(params.n_configs)],
        "packing_phi": [p.phi for p in packings],
        "packing_z": [float(p.metadata.get("z_mean", float("nan"))) for p in packings],
        "packing_time_s": t_pack, "snapshots": snaps,
    }
    if not params.legacy:
        meta["mixture"] = mix.to_dict()
        meta["fraction"] = params.fraction
        meta["placement"] = "draw" if params.drawn else "replace"
        meta["thresholds"] = thresholds(tables[params.rcs[0]], params, mix)
        if params.mixture != "equal":
            eq = StudyParams.from_dict({**params.to_dict(), "mixture": "equal",
                                        "fraction": "number", "placement": "replace",
                                        "rcs": [params.rcs[0]], "rigidity": False})
            eq_rows = []
            for c in tqdm(range(eq.n_configs), desc="equal-size model", unit="config",
                          disable=not progress):
                p, _ = get_packing(c, eq, seed, packdir)
                eq_rows.extend(analyze_packing(p, c, eq, seed))
            eq_table = aggregate_study(eq_rows, eq.rcs[0], eq)
            write_csv(out / "equal_model.csv", eq_table, table_columns(eq))
            meta["equal_model"] = {"thresholds": thresholds(eq_table, eq), "table": eq_table}
        meta["extra_sections"] = _mixture_sections(params, mix, meta)
    if rig_rows:
        meta["extra_sections"] = meta.get("extra_sections", []) + _rigidity_outputs(
            rig_rows, params, out, meta)
    meta["wall_time_s"] = time.perf_counter() - t_start
    write_report(out / "report.md", tables, params, seed, meta, snaps)
    meta["wall_time_s"] = time.perf_counter() - t_start
    with atomic_write(out / "percolation.json") as tmp:
        Path(tmp).write_text(json.dumps({**meta, "tables": {_rc_tag(k): v for k, v in
                                                           tables.items()}}, indent=1))
    meta["tables"] = tables
    return meta
