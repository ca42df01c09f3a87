"""Seeds and packings of the percolation study: the packing cache (reused only when its
metadata matches the study's parameters and seed) and the packings with species drawn before
packing.

Seeds: configuration c uses the packing seed ``SeedSequence(seed, spawn_key=(c, 0))`` (its first
32-bit word, an int, so it is stored in the packing's metadata) and replacement draw r the seed
``SeedSequence(seed, spawn_key=(c, 1, r))``: adding configurations or draws keeps the earlier
ones unchanged, and every task is reproducible on its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...mixture import replacement_order
from ...packing import Packing
from ..packing_cache import cached, made_with, protocol_parameters
from .params import StudyParams, study_mixture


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
    return protocol_parameters(params.n, **params.protocol_kwargs())


def _packing_matches(p: Packing, params: StudyParams, pseed: int) -> bool:
    """True if ``p`` was made by the paper protocol with this study's parameters and seed."""
    return made_with(p, expected_protocol_parameters(params), pseed,
                     required=("n", *params.protocol_kwargs()))


def get_packing(config_index: int, params, seed: int, packing_dir=None) -> tuple[Packing, bool]:
    """The packing of one configuration: reused from ``packing_dir`` when a file with matching
    parameters and seed is there, otherwise generated (and written there).

    Returns:
        (packing, reused)

    Raises:
        ValueError: the file exists but is not a readable GSD file.
    """
    from ...protocols import paper_protocol

    params = StudyParams.from_dict(params)
    pseed = packing_seed(seed, config_index)
    if params.mixture != "equal":  # a custom mixture with equal sizes: its own distribution
        md = study_mixture(params).draw(params.n, 0.0, size_seed=pseed,
                                        order=np.arange(params.n))
        p = paper_protocol(seed=pseed, phi0=params.phi0, energy_tol=params.energy_tol,
                           diameters_in=md.diameters)
        p.metadata["study"] = {"seed": int(seed), "config": int(config_index)}
        return p, False
    study = {"seed": int(seed), "config": int(config_index)}

    def make():
        return paper_protocol(params.n, seed=pseed, **params.protocol_kwargs())

    if packing_dir is None:
        p = make()
        p.metadata["study"] = study
        return p, False
    return cached(packing_path(packing_dir, params, seed, config_index), make,
                  expected_protocol_parameters(params), pseed,
                  required=("n", *params.protocol_kwargs()), extra={"study": study})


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
    from ...protocols import paper_protocol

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
