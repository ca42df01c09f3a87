"""GSD as OVITO and HOOMD read it: frame steps, metadata as text, bonds."""

import json

import gsd.fl
import gsd.hoomd
import numpy as np
import pytest

from gelgrain import Box, Packing
from gelgrain.analysis.rigidity import coated_bonds
from gelgrain.cli import main
from gelgrain.io.gsd import packing_to_frame, read_packing, write_packing

from .conftest import make_random


def test_trajectory_frames_carry_their_step(tmp_path):
    path = tmp_path / "traj.gsd"
    p = make_random(n=40)
    for step in (0, 250, 500):
        q = p.replace()
        q.metadata["step"] = step
        write_packing(path, q, mode="a")  # the first call creates the file
    with gsd.hoomd.open(path) as t:
        assert [int(f.configuration.step) for f in t] == [0, 250, 500]
    # an explicit step wins over the metadata
    assert packing_to_frame(p, step=9).configuration.step == 9


def test_metadata_is_a_text_chunk_and_round_trips(tmp_path):
    p = make_random(n=30)
    p.metadata.update({"protocol": "paper", "phi": 0.645, "note": "coated \u00e9 grains",
                       "nested": {"a": [1, 2]}})
    path = tmp_path / "m.gsd"
    write_packing(path, p)
    with gsd.fl.open(path, mode="r") as f:
        raw = f.read_chunk(0, "log/gelgrain/metadata")
        assert not f.chunk_exists(0, "log/gelgrain/metadata_json")
    assert isinstance(raw, str)  # gsd's character chunk: read as text, not byte codes
    assert json.loads(raw)["note"] == "coated \u00e9 grains"
    assert raw.isascii()  # JSON escapes: any gsd >= 3.4 reader decodes it
    assert read_packing(path).metadata == json.loads(json.dumps(p.metadata))


def test_global_log_chunks_hold_no_per_particle_arrays(tmp_path):
    """OVITO turns every global ``log/`` chunk into one attribute: per-particle data (the
    exact float64 state included) belongs under ``log/particles/``."""
    p = make_random(n=50)
    write_packing(tmp_path / "g.gsd", p, extra={"coated": p.coated})
    with gsd.fl.open(tmp_path / "g.gsd", mode="r") as f:
        names = f.find_matching_chunk_names("log/")
        glob = [n for n in names if not n.startswith("log/particles/")]
        assert set(glob) == {"log/gelgrain/box", "log/gelgrain/metadata"}
        assert f.read_chunk(0, "log/particles/gelgrain_position").shape == (50, 3)
    q = read_packing(tmp_path / "g.gsd")
    np.testing.assert_array_equal(q.positions, p.positions)  # bit-exact float64
    np.testing.assert_array_equal(q.diameters, p.diameters)


def test_files_in_the_older_layout_are_still_read(tmp_path):
    """Metadata as uint8 JSON bytes and the exact state as global gelgrain/* chunks."""
    p = make_random(n=20)
    fr = packing_to_frame(p)
    text = fr.log.pop("gelgrain/metadata")
    fr.log["gelgrain/metadata_json"] = np.frombuffer(text.encode(), np.uint8).copy()
    fr.log["gelgrain/position"] = fr.log.pop("particles/gelgrain_position")
    fr.log["gelgrain/diameter"] = fr.log.pop("particles/gelgrain_diameter")
    with gsd.hoomd.open(tmp_path / "old.gsd", "w") as f:
        f.append(fr)
    q = read_packing(tmp_path / "old.gsd")
    assert q.metadata == json.loads(text)
    np.testing.assert_array_equal(q.positions, p.positions)


def test_bonds_round_trip_as_gsd_bonds(tmp_path):
    p = make_random(n=60, frac_coated=0.7, phi=0.7)
    pr = coated_bonds(p, 1.05)
    pairs = np.column_stack([pr.i, pr.j])
    assert len(pairs) > 5
    write_packing(tmp_path / "b.gsd", p, bonds=pairs, bond_type="coated")
    with gsd.hoomd.open(tmp_path / "b.gsd") as t:
        b = t[0].bonds
        assert b.N == len(pairs) and b.types == ["coated"]
        np.testing.assert_array_equal(b.group, pairs)
        np.testing.assert_array_equal(b.typeid, np.zeros(len(pairs)))
    # every bond joins two coated grains closer than r_c times the contact distance
    c = p.coated
    assert np.all(c[pairs[:, 0]] & c[pairs[:, 1]])
    with pytest.raises(ValueError, match="bonds: indices"):
        write_packing(tmp_path / "x.gsd", p, bonds=[[0, p.n]])
    with pytest.raises(ValueError, match="bonds: shape"):
        write_packing(tmp_path / "x.gsd", p, bonds=[0, 1, 2])


def test_rigidity_output_draws_the_coated_network(tmp_path):
    # simple cubic lattice at contact, all coated: 3 bonds per grain
    m = 4
    g = np.arange(m) - m / 2 + 0.25
    pos = np.array(np.meshgrid(g, g, g, indexing="ij")).reshape(3, -1).T
    pk = Packing(Box.cube(m), pos, np.ones(len(pos)), typeid=np.ones(len(pos), int))
    write_packing(tmp_path / "sc.gsd", pk)
    assert main(["rigidity", str(tmp_path / "sc.gsd"), "--kinds", "proxy", "--threshold",
                 "1"]) == 0
    with gsd.hoomd.open(tmp_path / "sc_rigidity.gsd") as t:
        b = t[0].bonds
        assert b.N == 3 * m**3 and b.types == ["coated"]
        assert np.all(np.bincount(b.group.ravel(), minlength=m**3) == 6)
    assert main(["rigidity", str(tmp_path / "sc.gsd"), "--kinds", "proxy", "--bonds",
                 "none", "--out", str(tmp_path / "nb.gsd")]) == 0
    with gsd.hoomd.open(tmp_path / "nb.gsd") as t:
        assert t[0].bonds.N == 0
