"""The LAMMPS deck of a frictional granular run (``pair gran/hooke/history``, or
``gran/hertz/history`` for a model with ``normal="hertz"``).

:func:`data_file_text` writes a :class:`gelgrain.granular.GranularState` as an ``atom_style
sphere`` data file (``id type diameter density x y z ix iy iz``, then ``Velocities``: ``id vx vy
vz wx wy wz``), every number as the shortest repr that reads back to the same float64; the box
is periodic in x and y, ``f`` in z with the state's z range. :func:`input_commands` gives the
commands of the same run: ``gran/hooke/history`` with the model's k_n, k_t, gamma_n, gamma_t,
mu (``newton off``, ``comm_modify vel yes``), ``fix nve/sphere``, ``fix gravity`` and ``fix
wall/gran hooke/history ... zplane`` for the floor and a ceiling. Only models LAMMPS's
classic style can say are accepted: one set of parameters for every pair of types and the
walls, no rolling
resistance, no well, torque arm R.

LAMMPS 22 Jul 2025 (the PyPI wheel) scales the floor's tangential spring by sqrt(delta R)
(Hooke too) and rescales its history on slip with the unscaled k_t: compare with
``HookeHistory(floor_tangential="lammps_contact_radius")``.
"""

from __future__ import annotations

import numpy as np

from .._kernels import granular as _kg


def _g(x) -> str:
    return repr(float(x))


def data_file_text(state) -> str:
    """The state as an ``atom_style sphere`` data file with velocities and spins."""
    h = state.box.to_matrix()
    if h[0, 1] != 0 or h[0, 2] != 0 or h[1, 2] != 0:
        raise ValueError("state.box: got a tilted box; expected an orthorhombic one")
    lx, ly, lz = h[0, 0], h[1, 1], h[2, 2]
    lines = ["gelgrain granular state", "", f"{state.n} atoms",
             f"{len(state.types)} atom types",
             f"{_g(-lx / 2)} {_g(lx / 2)} xlo xhi", f"{_g(-ly / 2)} {_g(ly / 2)} ylo yhi",
             f"{_g(-lz / 2)} {_g(lz / 2)} zlo zhi", "", "Atoms # sphere", ""]
    rho = state.density[state.typeid]
    for i in range(state.n):
        x = state.positions[i]
        im = state.images[i]
        lines.append(f"{i + 1} {state.typeid[i] + 1} {_g(state.diameters[i])} {_g(rho[i])} "
                     f"{_g(x[0])} {_g(x[1])} {_g(x[2])} {im[0]} {im[1]} 0")
    lines += ["", "Velocities", ""]
    for i in range(state.n):
        v = state.velocities[i]
        w = state.omegas[i]
        lines.append(f"{i + 1} {_g(v[0])} {_g(v[1])} {_g(v[2])} {_g(w[0])} {_g(w[1])} "
                     f"{_g(w[2])}")
    return "\n".join(lines) + "\n"


def classic_coefficients(model, state) -> tuple[float, float, float, float, float]:
    """(k_n, k_t, gamma_n, gamma_t, mu) of ``model`` for ``state`` if one set holds for every
    pair of types and the floor and nothing beyond gran/hooke/history is switched on; else
    ValueError naming what is not expressible."""
    if model.contact_torque:
        raise ValueError("model.contact_torque: got True; gran/hooke/history uses the arm R")
    pair, wall = model.tables(state.types, state.type_masses())
    cols = [_kg.KN, _kg.KT, _kg.GN, _kg.GT, _kg.MU, _kg.HERTZ]
    rows = np.vstack([pair[:, cols], wall[:, cols]])
    if np.any(rows != rows[0]):
        raise ValueError("model: got parameters that differ between pairs of types or the "
                         "floor (pair_params, floor_params or a restitution with unequal "
                         "masses); gran/hooke/history takes one set")
    for name, col in (("k_roll", _kg.KR), ("gamma_roll", _kg.GR), ("k_att", _kg.KA)):
        if np.any(pair[:, col] != 0) or np.any(wall[:, col] != 0):
            raise ValueError(f"model.{name}: got a nonzero value; gran/hooke/history has no "
                             "rolling resistance or well")
    return tuple(float(v) for v in rows[0, :5])


def input_commands(model, state, data_path, *, dt: float, n_steps: int, gravity: float = 0.0,
                   floor: float | None = None, ceiling: float | None = None,
                   skin: float = 0.3) -> list[str]:
    """The LAMMPS commands of ``granular.run(state, model, dt, n_steps, gravity=(0, 0,
    -gravity), floor=floor, walls=[Wall((0, 0, ceiling), (0, 0, -1))], skin=skin)`` reading
    ``data_path`` (the floor and the ceiling are LAMMPS's ``zplane lo hi``, which lets a
    grain touch the nearer of the two only: keep them more than a diameter apart)."""
    kn, kt, gn, gt, mu = classic_coefficients(model, state)
    coeffs = f"{_g(kn)} {_g(kt)} {_g(gn)} {_g(gt)} {_g(mu)} 1"
    style = "hertz/history" if model.normal == "hertz" else "hooke/history"
    cmds = ["units lj", "atom_style sphere", "atom_modify map array", "boundary p p f",
            "comm_modify vel yes", "newton off", f"read_data {data_path}",
            f"pair_style gran/{style} {coeffs}", "pair_coeff * *",
            f"neighbor {_g(skin)} bin", "neigh_modify delay 0 every 1 check yes",
            f"timestep {_g(dt)}", "fix 1 all nve/sphere"]
    if gravity:
        cmds.append(f"fix 2 all gravity {_g(gravity)} vector 0 0 -1")
    if floor is not None or ceiling is not None:
        lo = "NULL" if floor is None else _g(floor)
        hi = "NULL" if ceiling is None else _g(ceiling)
        cmds.append(f"fix 3 all wall/gran {style} {coeffs} zplane {lo} {hi}")
    cmds.append(f"run {int(n_steps)}")
    return cmds


DATA_NAME = "grains.data"
INPUT_NAME = "in.granular.lmp"


def export_granular(state, directory, model, *, dt: float, n_steps: int, gravity: float = 0.0,
                    floor: float | None = None, ceiling: float | None = None,
                    skin: float = 0.3) -> dict:
    """Write ``directory``/grains.data (:func:`data_file_text`) and in.granular.lmp
    (:func:`input_commands`, one command a line, reading the data file by its name) of the
    same run; the model is checked before anything is written. Returns {"data": path,
    "input": path}."""
    from pathlib import Path

    from .atomic import atomic_write

    classic_coefficients(model, state)  # refuses a model LAMMPS's classic style cannot say
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    cmds = input_commands(model, state, DATA_NAME, dt=dt, n_steps=n_steps, gravity=gravity,
                          floor=floor, ceiling=ceiling, skin=skin)
    paths = {"data": directory / DATA_NAME, "input": directory / INPUT_NAME}
    texts = {"data": data_file_text(state), "input": "\n".join(cmds) + "\n"}
    for key, path in paths.items():
        with atomic_write(path) as tmp:
            tmp.write_text(texts[key])
    return paths
