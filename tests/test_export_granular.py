"""``gelgrain export-lammps --granular``: the deck LAMMPS runs is gelgrain's run of the state."""

import os

import numpy as np

from gelgrain.cli import main
from gelgrain.granular import HookeHistory, run
from gelgrain.io.granular_gsd import write_granular_state

from .test_granular import _lammps_module, _lattice_state, _rel


def test_export_granular_deck_runs_as_gelgrain(tmp_path):
    st = _lattice_state(200, 5.0, 1.02, seed=4, z0=0.6)
    src = write_granular_state(tmp_path / "s.gsd", st, metadata={"floor": 0.0, "gravity": 0.02})
    out = tmp_path / "lmp"
    assert main(["export-lammps", str(src), str(out), "--granular", "--mu", "0.4",
                 "--gamma-n", "0.3", "--dt", "0.02", "--steps", "400"]) == 0
    text = (out / "in.granular.lmp").read_text()
    assert "pair_style gran/hooke/history 1.0 0.2857142857142857 0.3 0.15 0.4 1" in text
    assert "fix 2 all gravity 0.02 vector 0 0 -1" in text and "zplane 0.0 NULL" in text
    model = HookeHistory(kn=1.0, gamma_n=0.3, mu=0.4, floor_tangential="lammps_contact_radius")
    ref = run(st, model, dt=0.02, n_steps=400, gravity=(0, 0, -0.02), floor=0.0)
    lammps = _lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    cwd = os.getcwd()
    try:
        os.chdir(out)  # the deck reads grains.data by its name
        lmp.file("in.granular.lmp")
        n = lmp.extract_global("nlocal")
        order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:n]))
        v = np.array(lmp.numpy.extract_atom("v")[:n])[order]
        w = np.array(lmp.numpy.extract_atom("omega")[:n])[order]
    finally:
        os.chdir(cwd)
        lmp.close()
    assert len(ref.contacts()[0]) > 100
    assert _rel(ref.velocities, v) < 1e-8
    assert _rel(ref.omegas, w) < 1e-8


def test_export_granular_refuses_bad_input_before_writing(tmp_path):
    st = _lattice_state(50, 5.0, 1.02, seed=4, z0=0.6)
    src = write_granular_state(tmp_path / "s.gsd", st, metadata={"floor": 0.0})
    out = tmp_path / "lmp"
    assert main(["export-lammps", str(src), str(out), "--granular", "--dt", "5"]) == 1
    assert main(["export-lammps", str(src), str(out), "--granular", "--floor", "3"]) == 1
    assert not out.exists()


def test_export_granular_of_a_packing(tmp_path):
    from gelgrain import Box, Packing
    from gelgrain.io.gsd import write_packing

    rng = np.random.default_rng(0)
    pk = Packing(Box(6.0, 6.0, 20.0), rng.uniform(-2.0, 2.0, (20, 3)), np.ones(20))
    write_packing(tmp_path / "p.gsd", pk)
    assert main(["export-lammps", str(tmp_path / "p.gsd"), str(tmp_path / "o"), "--granular"]) == 0
    data = (tmp_path / "o" / "grains.data").read_text()
    assert "20 atoms" in data and "Velocities" in data
