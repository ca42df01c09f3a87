"""LAMMPS export: the deck run by the PyPI ``lammps`` wheel gives gelgrain's energy and forces."""

import ctypes
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gelgrain import Box, Packing
from gelgrain.cli import main
from gelgrain.io.gsd import write_packing
from gelgrain.io.lammps import data_file_text, export_lammps, lammps_box, pair_expression
from gelgrain.potentials import Harmonic, energy_and_forces

from .conftest import make_random

VENV_LIB = Path(sys.prefix) / "lib"


def _lammps_module():
    """Import the ``lammps`` module, preloading the mpich wheel's libmpi (it lives in
    ``<venv>/lib``, not on the loader path). Skips only outside CI when it is not installed."""
    for name in ("libmpi.so.12", "libmpi.so"):
        lib = VENV_LIB / name
        if lib.exists():
            ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
            break
    try:
        import lammps
    except ImportError as exc:
        if os.environ.get("CI"):
            raise AssertionError(f"lammps is in the test extra but cannot be imported: {exc}") \
                from exc
        pytest.skip(f"lammps not installed ({exc}); pip install 'lammps[mpi]'")
    return lammps


def _lammps_energy_forces(paths):
    lammps = _lammps_module()
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite",
                                 "-var", "data", str(paths["data"])])
    try:
        lmp.file(str(paths["model"]))
        lmp.command("run 0")
        pe = float(lmp.extract_compute("thermo_pe", 0, 0))
        nlocal = lmp.extract_global("nlocal")
        ids = np.array(lmp.numpy.extract_atom("id")[:nlocal])
        f = np.array(lmp.numpy.extract_atom("f")[:nlocal])
        x = np.array(lmp.numpy.extract_atom("x")[:nlocal])
        order = np.argsort(ids)
        return pe, f[order], x[order]
    finally:
        lmp.close()


def _with_images(p, seed=0):
    """Same configuration with random nonzero images (unwrapped positions moved by h @ image)."""
    rng = np.random.default_rng(seed)
    img = rng.integers(-2, 3, size=(p.n, 3))
    return p.replace(images=img)


CASES = {
    "cube": dict(tilt=(0.0, 0.0, 0.0), pot=Harmonic()),
    "triclinic_shifted": dict(tilt=(0.3, -0.2, 0.15), pot=Harmonic(k_att=0.2, rc=1.1,
                                                                   shift_well=True)),
    "pair_params": dict(tilt=(0.0, 0.1, 0.0), pot=Harmonic(
        k=2.0, k_att=0.05, rc=1.2, pair_params={("uncoated", "coated"): {"k": 0.5}})),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_lammps_energy_and_forces_match(tmp_path, case):
    spec = CASES[case]
    p = _with_images(make_random(n=250, phi=0.62, seed=7, tilt=spec["tilt"], frac_coated=0.6))
    pot = spec["pot"]
    e, f = energy_and_forces(p, pot)
    # the configuration has overlaps and well-range coated pairs: both branches are exercised
    assert e > 1.0
    paths = export_lammps(p, tmp_path, pot)
    pe, fl, xl = _lammps_energy_forces(paths)
    assert abs(pe - e) <= 1e-10 * abs(e)
    assert np.max(np.abs(fl - f)) <= 1e-10 * np.max(np.abs(f))
    # LAMMPS read back exactly the positions (up to its own periodic remap of the box)
    d = p.box.wrap(xl - p.positions)
    assert np.max(np.abs(d)) < 1e-12


def test_well_energy_alone_matches(tmp_path):
    """Two coated grains inside the well only (no overlap): energy k_att/2 (r - s)^2."""
    p = Packing(Box.cube(6.0), [[0.0, 0.0, 0.0], [1.03, 0.0, 0.0]], [1.0, 1.0], [1, 1])
    pot = Harmonic(k_att=0.1, rc=1.05)
    e, f = energy_and_forces(p, pot)
    assert e == pytest.approx(0.05 * 0.03**2, rel=1e-12)
    pe, fl, _ = _lammps_energy_forces(export_lammps(p, tmp_path, pot))
    assert pe == pytest.approx(e, rel=1e-10)
    np.testing.assert_allclose(fl, f, rtol=1e-10, atol=1e-16)
    # uncoated pair at the same distance: no interaction in either code
    q = p.replace(typeid=np.array([0, 1]))
    assert energy_and_forces(q, pot)[0] == 0.0
    pe0, fl0, _ = _lammps_energy_forces(export_lammps(q, tmp_path / "q", pot))
    assert pe0 == 0.0 and np.all(fl0 == 0.0)


def test_data_file_exact_round_trip(tmp_path):
    p = _with_images(make_random(n=40, seed=2, tilt=(0.2, 0.0, -0.1)))
    text = data_file_text(p)
    lines = text.splitlines()
    assert "40 atoms" in lines and "2 atom types" in lines
    start = lines.index("Atoms # sphere") + 2
    rows = np.array([[float(v) for v in ln.split()] for ln in lines[start:start + p.n]])
    np.testing.assert_array_equal(rows[:, 0], np.arange(1, p.n + 1))
    np.testing.assert_array_equal(rows[:, 1] - 1, p.typeid)
    np.testing.assert_array_equal(rows[:, 2], p.diameters)  # %.17g: bit exact
    np.testing.assert_array_equal(rows[:, 4:7], p.positions)
    np.testing.assert_array_equal(rows[:, 7:10], p.images)
    # every mass is 1: density * pi/6 d^3
    np.testing.assert_allclose(rows[:, 3] * np.pi / 6 * rows[:, 2] ** 3, 1.0, rtol=1e-15)
    (xlo, xhi), _, _, (xy, xz, yz) = lammps_box(p)
    h = p.box.to_matrix()
    assert xhi - xlo == pytest.approx(p.box.Lx, rel=1e-15)
    assert (xy, xz, yz) == (h[0, 1], h[0, 2], h[1, 2])
    assert f"{xy!r} {xz!r} {yz!r} xy xz yz" in lines
    # an orthorhombic box has no tilt line
    assert "xy xz yz" not in data_file_text(make_random(n=10))


def test_pair_expression_terms():
    assert pair_expression(1.0, 0.0, 1.05, False) == "0.5*1.0*(s-r)^2*step(s-r);s=radi+radj"
    e = pair_expression(1.0, 0.1, 1.05, True)
    assert "step(1.05*s-r)" in e and "-0.5*0.1*((1.05-1)*s)^2" in e


def test_minimize_deck_runs_with_mpi_lmp(tmp_path):
    """The generated FIRE deck runs in the lmp executable and reaches the force tolerance."""
    _lammps_module()
    lmp = Path(sys.prefix) / "bin" / "lmp"
    if not lmp.exists():
        pytest.skip("no lmp executable in this environment")
    p = make_random(n=80, phi=0.62, seed=4)
    paths = export_lammps(p, tmp_path, Harmonic(), ftol=1e-9)
    env = dict(os.environ, LD_LIBRARY_PATH=f"{VENV_LIB}:{os.environ.get('LD_LIBRARY_PATH', '')}",
               OMP_NUM_THREADS="1")
    out = subprocess.run([str(lmp), "-in", paths["minimize"].name, "-log", "none", "-nocite"],
                         cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert "Stopping criterion = force tolerance" in out.stdout
    dump = np.loadtxt(tmp_path / "final.dump", skiprows=9)
    assert dump.shape == (p.n, 8)
    # gelgrain's forces at LAMMPS's minimum agree and are below the tolerance
    q = p.replace(positions=dump[:, 2:5], images=np.zeros((p.n, 3), np.int64))
    _, f = energy_and_forces(q, Harmonic())
    np.testing.assert_allclose(dump[:, 5:8], f, rtol=0, atol=1e-12)
    assert np.max(np.linalg.norm(f, axis=1)) < 1e-9


def test_cli_export(tmp_path, capsys):
    p = make_random(n=30, seed=1)
    write_packing(tmp_path / "p.gsd", p)
    rc = main(["export-lammps", str(tmp_path / "p.gsd"), str(tmp_path / "out"), "--k-att", "0.2",
               "--rc", "1.1", "--ftol", "1e-7"])
    assert rc == 0
    model = (tmp_path / "out" / "model.lmp").read_text()
    assert "pair_style lepton/sphere" in model and "0.5*0.2*(r-s)^2" in model
    assert "variable ftol index 1e-07" in (tmp_path / "out" / "in.minimize.lmp").read_text()
    assert "mpirun" in capsys.readouterr().out


def test_bad_input(tmp_path):
    p = make_random(n=10)
    with pytest.raises(TypeError, match="potential"):
        export_lammps(p, tmp_path, potential="harmonic")
    with pytest.raises(ValueError, match="ftol"):
        export_lammps(p, tmp_path, ftol=-1.0)
    assert main(["export-lammps", str(tmp_path / "missing.gsd"), str(tmp_path / "o")]) == 1
