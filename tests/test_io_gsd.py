import gsd.hoomd
import numpy as np
import pytest

from gelgrain import Packing
from gelgrain.io.gsd import read_packing, write_packing

from .conftest import make_random


def test_roundtrip_exact(tmp_path):
    p = make_random(n=100, seed=1, tilt=(0.1, 0.0, -0.05))
    p.metadata.update({"protocol": "test", "seed": 3, "phi": p.phi})
    f = tmp_path / "p.gsd"
    write_packing(f, p)
    q = read_packing(f)
    assert np.array_equal(q.positions, p.positions)
    assert np.array_equal(q.diameters, p.diameters)
    assert np.array_equal(q.typeid, p.typeid)
    assert np.array_equal(q.images, p.images)
    assert q.box == p.box and q.types == p.types
    assert q.metadata == p.metadata
    # readable by plain gsd.hoomd (and so by OVITO/freud)
    with gsd.hoomd.open(f) as t:
        fr = t[0]
        assert fr.particles.N == 100
        assert np.allclose(fr.particles.position, p.positions, atol=1e-5)
        assert list(fr.particles.types) == ["uncoated", "coated"]


def test_extra_particle_data_and_append(tmp_path):
    p = make_random(n=20, seed=2)
    f = tmp_path / "t.gsd"
    write_packing(f, p, extra={"cluster_id": np.arange(20), "rigid": np.ones(20, bool)})
    write_packing(f, p, mode="a")
    with gsd.hoomd.open(f) as t:
        assert len(t) == 2
        assert np.array_equal(t[0].log["particles/cluster_id"], np.arange(20))
    assert read_packing(f, frame=0).n == 20


def test_bad_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_packing(tmp_path / "missing.gsd")
    bad = tmp_path / "bad.gsd"
    bad.write_text("not a gsd file")
    with pytest.raises(ValueError, match="not a readable GSD"):
        read_packing(bad)


def test_packing_validation():
    with pytest.raises(ValueError, match="positions"):
        Packing([3, 3, 3], np.zeros((4, 2)), np.ones(4))
    with pytest.raises(ValueError, match="non-finite"):
        Packing([3, 3, 3], [[0, 0, np.nan]], [1.0])
    with pytest.raises(ValueError, match="diameters"):
        Packing([3, 3, 3], np.zeros((2, 3)), [1.0, -1.0])
    with pytest.raises(ValueError, match="typeid"):
        Packing([3, 3, 3], np.zeros((2, 3)), [1.0, 1.0], typeid=[0, 5])
