"""Parameters of the percolation study: :class:`StudyParams` and the study's mixture."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..._validate import check_int, check_real
from ...analysis.clusters import check_rc
from ...analysis.percolation import default_alphas
from ...mixture import (
    Gaussian,
    Mixture,
    Species,
    check_alpha,
    check_fraction_kind,
    get_mixture,
)

DEFAULT_N = 10000


PLACEMENTS = ("auto", "replace", "draw")


PEBBLE_KINDS = ("central", "frictional")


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
        rigidity (bool): run the rigidity study (:mod:`gelgrain.studies.rigidity`:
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
        no pebble game): the outputs then have exactly the columns of
        :data:`gelgrain.studies.percolation.tables.CSV_COLUMNS`."""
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
