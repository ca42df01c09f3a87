import numpy as np
import pytest

from gelgrain import potentials
from gelgrain.analysis.contacts import backbone, rattler_mask
from gelgrain.protocols import bisection_protocol, diameters, paper_protocol, size_stats


def test_size_distributions():
    d = diameters(20000, "gaussian", 0.2, seed=1)
    st = size_stats(d)
    assert st["mean"] == pytest.approx(1.0)
    # truncation at +-2.5 sigma lowers the CV a little below 0.2
    assert 0.18 < st["cv"] < 0.2
    assert st["min"] >= (1 - 2.5 * 0.2) / 1.01 and st["max"] <= (1 + 2.5 * 0.2) / 0.99
    b = diameters(1000, "bidisperse", seed=1)
    vals = np.unique(np.round(b, 12))
    assert len(vals) == 2 and vals[1] / vals[0] == pytest.approx(1.4)
    assert np.array_equal(diameters(10, "mono"), np.ones(10))
    assert np.array_equal(diameters(500, seed=3), diameters(500, seed=3))


def test_bad_protocol_arguments():
    with pytest.raises(ValueError, match="n"):
        paper_protocol(1)
    with pytest.raises(ValueError, match="polydispersity"):
        diameters(10, polydispersity=-0.1)
    with pytest.raises(ValueError, match="phi0"):
        paper_protocol(100, phi0=1.2)
    with pytest.raises(ValueError, match="distribution"):
        diameters(10, "lognormal")


def test_paper_protocol_small():
    p = paper_protocol(1000, seed=2)
    m = p.metadata
    assert m["energy"] < 1e-3
    assert potentials.energy(p) == pytest.approx(m["energy"])
    assert m["protocol"] == "paper" and m["seed"] == 2 and "gelgrain_version" in m
    assert 0.62 < p.phi <= 0.645 + 1e-12
    # same seed, same packing
    q = paper_protocol(1000, seed=2)
    assert np.array_equal(p.positions, q.positions)


def test_rattlers_are_underconnected():
    p = paper_protocol(1000, seed=4)
    r = rattler_mask(p)
    bb = backbone(p)
    assert bb["rattler_fraction"] == pytest.approx(r.mean())
    assert bb["z_backbone"] >= bb["z_all"]


@pytest.mark.slow
def test_bisection_monodisperse_jamming():
    """O'Hern et al. 2003: phi_J = 0.639 and Z = 6 (isostatic) for monodisperse 3D spheres."""
    p = bisection_protocol(1000, distribution="mono", seed=1)
    m = p.metadata
    assert 1e-16 <= m["energy"] / p.n <= 2e-16
    assert 0.63 <= m["phi_J"] <= 0.65
    assert 5.9 <= m["z_backbone"] <= 6.2
