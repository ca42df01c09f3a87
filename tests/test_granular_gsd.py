"""Granular states to GSD and back: a run continued from the file is the uninterrupted run, bit for
bit (contact, rolling, wall and bond history included)."""

import gsd.hoomd
import numpy as np
import pytest

from gelgrain import Box
from gelgrain.granular import GranularState, HookeHistory, Wall, run
from gelgrain.io.granular_gsd import read_granular_state, write_granular_state

FIELDS = ("positions", "velocities", "omegas", "forces", "torques", "images", "diameters",
          "typeid", "density")


def _pour(n=150, seed=3):
    """Two types (the second coated) on a jittered lattice above the floor z = 0, moving."""
    rng = np.random.default_rng(seed)
    m = 5
    cells = [(ix, iy, iz) for iz in range(n // (m * m) + 1) for ix in range(m)
             for iy in range(m)][:n]
    pos = np.array([[-2.5 + ix + 0.5, -2.5 + iy + 0.5, 0.6 + iz] for ix, iy, iz in cells])
    pos += rng.uniform(-0.05, 0.05, pos.shape)
    typeid = (rng.random(n) < 0.5).astype(np.int64)
    d = rng.uniform(0.9, 1.1, n)
    box = Box(5.0, 5.0, 2.0 * pos[:, 2].max() + 12.0)
    return GranularState(box, pos, d, typeid, density=[1.0, 1.3],
                         velocities=rng.normal(0.0, 0.1, (n, 3)),
                         omegas=rng.normal(0.0, 0.1, (n, 3)))


MODEL = HookeHistory(kn=1.0, restitution=0.5, mu=0.5, k_roll=0.3, gamma_roll=0.05, mu_roll=0.2,
                     bond_lifetime=200.0,
                     pair_params={("coated", "coated"): {"k_att": 0.05, "r_c": 1.1}})
# a plate coming down onto the pile: a wall that moves and has its own history
PLATE = Wall((0.0, 0.0, 6.0), (0.0, 0.0, -1.0), (0.0, 0.0, -0.002))
KW = {"dt": 0.02, "gravity": (0.0, 0.0, -0.02), "floor": 0.0, "seed": 5}


def test_restart_from_gsd_is_bit_identical(tmp_path):
    st = _pour()
    whole = run(st, MODEL, n_steps=1500, walls=(PLATE,), **KW)
    mid = run(st, MODEL, n_steps=700, walls=(PLATE,), **KW)
    path = write_granular_state(tmp_path / "ckpt.gsd", mid, metadata={"seed": 5, "mu": 0.5})
    back, meta = read_granular_state(path, with_metadata=True)
    assert meta == {"seed": 5, "mu": 0.5}
    assert back.step == 700 and back.walls == mid.walls
    pairs, shear = mid.contacts()
    assert len(pairs) > 100 and np.abs(shear).max() > 0  # history to carry
    assert len(mid.bonds()) > 0
    for got, want in zip(back.contacts(), mid.contacts(), strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(back.bonds(), mid.bonds())
    rest = run(back, MODEL, n_steps=800, walls=back.walls, **KW)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(rest, name), getattr(whole, name), err_msg=name)
    for got, want in zip(rest.contacts(), whole.contacts(), strict=True):
        np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(rest.bonds(), whole.bonds())
    assert rest.step == whole.step == 1500 and rest.walls == whole.walls


def test_gsd_lists_contacts_by_grains_and_viewers_read_it(tmp_path):
    st = run(_pour(), MODEL, n_steps=400, **KW)
    path = write_granular_state(tmp_path / "s.gsd", st)
    with gsd.hoomd.open(path) as f:
        fr = f[0]
    np.testing.assert_allclose(fr.particles.position, st.positions, atol=1e-5)
    assert fr.configuration.step == 400
    pairs, shear = st.contacts()
    np.testing.assert_array_equal(fr.log["gelgrain/granular/contacts_ij"], pairs)
    np.testing.assert_array_equal(fr.log["gelgrain/granular/contacts_shear"], shear)
    assert np.all(pairs[:, 0] < pairs[:, 1])


def test_fresh_state_round_trips_and_bad_files_are_refused(tmp_path):
    st = _pour(40)
    back = read_granular_state(write_granular_state(tmp_path / "a.gsd", st))
    for name in ("positions", "velocities", "omegas", "images", "diameters", "typeid"):
        np.testing.assert_array_equal(getattr(back, name), getattr(st, name))
    assert back.forces is None and back._engine is None
    np.testing.assert_array_equal(run(back, MODEL, n_steps=50, **KW).positions,
                                  run(st, MODEL, n_steps=50, **KW).positions)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_granular_state(tmp_path / "none.gsd")
    other = tmp_path / "plain.gsd"
    with gsd.hoomd.open(other, mode="w") as f:
        fr = gsd.hoomd.Frame()
        fr.particles.N = 1
        fr.particles.position = np.zeros((1, 3), np.float32)
        f.append(fr)
    with pytest.raises(ValueError, match="no granular state"):
        read_granular_state(other)
