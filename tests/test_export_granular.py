"""``gelgrain export-lammps --granular``: the deck LAMMPS runs is gelgrain's run of the state."""

import os

import numpy as np

from gelgrain import Box
from gelgrain.cli import main
from gelgrain.granular import GranularState, HookeHistory, run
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


def _run_deck(out):
    """Run DIR/in.granular.lmp in LAMMPS; (v, omega) in gelgrain's order."""
    lammps = _lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    cwd = os.getcwd()
    try:
        os.chdir(out)  # the deck reads grains.data by its name
        lmp.file("in.granular.lmp")
        n = lmp.extract_global("nlocal")
        order = np.argsort(np.array(lmp.numpy.extract_atom("id")[:n]))
        return (np.array(lmp.numpy.extract_atom("v")[:n])[order],
                np.array(lmp.numpy.extract_atom("omega")[:n])[order])
    finally:
        os.chdir(cwd)
        lmp.close()


def test_export_granular_hertz_deck_runs_as_gelgrain(tmp_path):
    """--normal hertz writes gran/hertz/history (needs --gamma-n); LAMMPS's run of the deck
    is gelgrain's run with normal='hertz'."""
    st = _lattice_state(200, 5.0, 1.02, seed=4, z0=0.6)
    src = write_granular_state(tmp_path / "s.gsd", st, metadata={"floor": 0.0, "gravity": 0.02})
    out = tmp_path / "lmp"
    args = ["export-lammps", str(src), str(out), "--granular", "--normal", "hertz", "--k",
            "20", "--mu", "0.4", "--dt", "0.01", "--steps", "400"]
    assert main(args) == 1 and not out.exists()  # no --gamma-n
    assert main([*args, "--gamma-n", "0.3", "--dt", "2"]) == 1 and not out.exists()
    assert main([*args, "--gamma-n", "0.3", "--k-roll", "1"]) == 1 and not out.exists()
    assert main([*args, "--gamma-n", "0.3"]) == 0
    text = (out / "in.granular.lmp").read_text()
    assert "pair_style gran/hertz/history 20.0 5.7142857142857135 0.3 0.15 0.4 1" in text
    assert "wall/gran hertz/history" in text
    model = HookeHistory(kn=20.0, gamma_n=0.3, mu=0.4, normal="hertz",
                         floor_tangential="lammps_contact_radius")
    ref = run(st, model, dt=0.01, n_steps=400, gravity=(0, 0, -0.02), floor=0.0)
    v, w = _run_deck(out)
    assert len(ref.contacts()[0]) > 100
    assert _rel(ref.velocities, v) < 1e-8
    assert _rel(ref.omegas, w) < 1e-8


def test_export_granular_rolling_twisting_deck_runs_as_gelgrain(tmp_path):
    """Rolling and twisting resistance give the pair granular deck (linear_history, lever
    arm at the contact point, rolling sds, twisting sds), run by LAMMPS as by gelgrain (a
    heap clear of the periodic faces, see test_granular_contacts)."""
    lat = _lattice_state(200, 5.0, 1.02, seed=4, z0=0.6)
    st = GranularState(Box(11.0, 11.0, lat.box.to_matrix()[2, 2]), lat.positions,
                       lat.diameters, lat.typeid, density=lat.density,
                       velocities=lat.velocities, omegas=lat.omegas)
    src = write_granular_state(tmp_path / "s.gsd", st, metadata={"floor": 0.0, "gravity": 0.02})
    out = tmp_path / "lmp"
    assert main(["export-lammps", str(src), str(out), "--granular", "--mu", "0.4",
                 "--gamma-n", "0.3", "--dt", "0.02", "--steps", "400", "--k-roll", "0.5",
                 "--gamma-roll", "0.2", "--mu-roll", "0.1", "--k-twist", "0.2",
                 "--gamma-twist", "0.1", "--mu-twist", "0.05"]) == 0
    text = (out / "in.granular.lmp").read_text()
    assert "pair_style granular" in text
    assert "rolling sds 0.5 0.2 0.1 twisting sds 0.2 0.1 0.05" in text
    model = HookeHistory(kn=1.0, gamma_n=0.3, mu=0.4, tangential="linear_history",
                         contact_torque=True, k_roll=0.5, gamma_roll=0.2, mu_roll=0.1,
                         k_twist=0.2, gamma_twist=0.1, mu_twist=0.05)
    ref = run(st, model, dt=0.02, n_steps=400, gravity=(0, 0, -0.02), floor=0.0)
    assert np.abs(ref.positions[:, :2]).max() < 5.0
    v, w = _run_deck(out)
    assert _rel(ref.velocities, v) < 1e-8
    assert _rel(ref.omegas, w) < 1e-8
