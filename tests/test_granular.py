"""Frictional granular dynamics: LAMMPS gran/hooke/history agreement and analytic checks."""

import ctypes
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from gelgrain import Box
from gelgrain.granular import (
    GranularState,
    HookeHistory,
    contact_forces,
    run,
)

VENV_LIB = Path(sys.prefix) / "lib"


def _lammps_module():
    """The ``lammps`` module with the mpich wheel's libmpi preloaded (as test_lammps_export)."""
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


def _lattice_state(n, L, spacing, seed, z0=0.6, vel=0.1, omega=0.1, types=2):
    """Grains on a jittered lattice above z = 0 (overlapping where d_i + d_j > 2 spacing),
    two types of different size and density, random velocities and spins."""
    rng = np.random.default_rng(seed)
    m = round(L / spacing)
    cells = [(ix, iy, iz) for iz in range(n // (m * m) + 1) for ix in range(m)
             for iy in range(m)][:n]
    pos = np.array([[-L / 2 + spacing * (ix + 0.5), -L / 2 + spacing * (iy + 0.5),
                     z0 + spacing * iz] for ix, iy, iz in cells])
    pos += rng.uniform(-0.05, 0.05, pos.shape)
    typeid = (rng.random(n) < 0.5).astype(np.int64) if types == 2 else np.zeros(n, np.int64)
    d = rng.uniform(0.9, 1.1, n) * np.where(typeid == 1, 1.05, 1.0)
    height = pos[:, 2].max() + 3.0
    box = Box(L, L, 2.0 * height + 6.0)
    return GranularState(box, pos, d, typeid, density=[1.0, 1.3],
                         velocities=rng.normal(0.0, vel, (n, 3)),
                         omegas=rng.normal(0.0, omega, (n, 3)))


def _f(x):
    """Shortest repr that reads back to the same float64."""
    return repr(float(x))


def _lammps_run(tmp_path, state, kn, kt, gn, gt, mu, dt, n_steps, g, floor):
    """Run the state in LAMMPS (gran/hooke/history, fix nve/sphere, gravity, wall/gran);
    returns x (unwrapped), v, omega, f, torque in gelgrain's order."""
    lammps = _lammps_module()
    h = state.box.to_matrix()
    lx, ly, lz = h[0, 0], h[1, 1], h[2, 2]
    lines = ["gelgrain granular test", "", f"{state.n} atoms", f"{len(state.types)} atom types",
             f"{_f(-lx / 2)} {_f(lx / 2)} xlo xhi", f"{_f(-ly / 2)} {_f(ly / 2)} ylo yhi",
             f"{_f(-lz / 2)} {_f(lz / 2)} zlo zhi", "", "Atoms # sphere", ""]
    for i in range(state.n):
        x = state.positions[i]
        im = state.images[i]
        lines.append(f"{i + 1} {state.typeid[i] + 1} {_f(state.diameters[i])} "
                     f"{_f(state.density[state.typeid[i]])} {_f(x[0])} {_f(x[1])} {_f(x[2])} "
                     f"{im[0]} {im[1]} 0")
    lines += ["", "Velocities", ""]
    for i in range(state.n):
        v = state.velocities[i]
        w = state.omegas[i]
        lines.append(f"{i + 1} {_f(v[0])} {_f(v[1])} {_f(v[2])} {_f(w[0])} {_f(w[1])} {_f(w[2])}")
    data = tmp_path / "grains.data"
    data.write_text("\n".join(lines) + "\n")
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        coeffs = f"{_f(kn)} {_f(kt)} {_f(gn)} {_f(gt)} {_f(mu)} 1"
        for cmd in ["units lj", "atom_style sphere", "atom_modify map array",
                    "boundary p p f", "comm_modify vel yes", "newton off",
                    f"read_data {data}",
                    f"pair_style gran/hooke/history {coeffs}", "pair_coeff * *",
                    "neighbor 0.3 bin", "neigh_modify delay 0 every 1 check yes",
                    f"timestep {_f(dt)}", "fix 1 all nve/sphere",
                    f"fix 2 all gravity {_f(g)} vector 0 0 -1"]:
            lmp.command(cmd)
        if floor is not None:
            lmp.command(f"fix 3 all wall/gran hooke/history {coeffs} zplane {_f(floor)} NULL")
        lmp.command(f"run {n_steps}")
        nlocal = lmp.extract_global("nlocal")
        assert nlocal == state.n
        ids = np.array(lmp.numpy.extract_atom("id")[:nlocal])
        order = np.argsort(ids)
        out = {}
        for name in ("x", "v", "omega", "f", "torque"):
            out[name] = np.array(lmp.numpy.extract_atom(name)[:nlocal])[order]
        img = np.array(lmp.numpy.extract_atom("image")[:nlocal])[order].astype(np.int64)
        # image flags packed 10 bits each (IMGMAX = 512)
        ix = (img & 1023) - 512
        iy = ((img >> 10) & 1023) - 512
        out["x"] = out["x"] + np.stack([ix * lx, iy * ly, np.zeros_like(ix)], axis=1)
        return out
    finally:
        lmp.close()


def _rel(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


def _model(kn, kt, gn, gt, mu, floor_tangential="lammps_contact_radius"):
    return HookeHistory(kn=kn, kt=kt, gamma_n=gn, gamma_t=gt, mu=mu,
                        floor_tangential=floor_tangential)


PARAMS = dict(kn=1.0, kt=2.0 / 7.0, gn=0.5, gt=0.25, mu=0.3)


def test_forces_of_one_configuration_match_lammps(tmp_path):
    """Setup pass (history zero): normal spring and dashpot, tangential dashpot, the Coulomb
    cap, torques, the floor; then one step, where the history enters."""
    st = _lattice_state(300, 6.0, 0.97, seed=1, z0=0.45)
    m = _model(**PARAMS)
    f, tq = contact_forces(st, m, dt=0.02, gravity=(0, 0, -0.01), floor=0.0)
    ref = _lammps_run(tmp_path, st, *PARAMS.values(), dt=0.02, n_steps=0, g=0.01, floor=0.0)
    assert np.count_nonzero(np.any(tq != 0, axis=1)) > 100
    assert _rel(f, ref["f"]) < 1e-12
    assert _rel(tq, ref["torque"]) < 1e-12
    one = run(st, m, dt=0.02, n_steps=1, gravity=(0, 0, -0.01), floor=0.0)
    ref = _lammps_run(tmp_path, st, *PARAMS.values(), dt=0.02, n_steps=1, g=0.01, floor=0.0)
    assert _rel(one.forces, ref["f"]) < 1e-12
    assert _rel(one.torques, ref["torque"]) < 1e-12
    assert _rel(one.omegas, ref["omega"]) < 1e-12


def test_pour_trajectory_matches_lammps(tmp_path):
    """300 grains of two sizes and densities falling onto the floor, 500 steps: contacts
    form, slide and end, the list is rebuilt; positions, velocities and spins as LAMMPS's."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _model(**PARAMS)
    out = run(st, m, dt=0.02, n_steps=500, gravity=(0, 0, -0.02), floor=0.0)
    ref = _lammps_run(tmp_path, st, *PARAMS.values(), dt=0.02, n_steps=500, g=0.02, floor=0.0)
    e = out._engine
    assert out.list_builds >= 5
    assert np.count_nonzero(e["wtouch"]) > 20
    assert len(out.contacts()[0]) > 300
    assert _rel(out.unwrapped_positions(), ref["x"]) < 1e-8
    assert _rel(out.velocities, ref["v"]) < 1e-8
    assert _rel(out.omegas, ref["omega"]) < 1e-8
