"""The LAMMPS deck of a frictional granular run (``pair gran/hooke/history``, or
``gran/hertz/history`` for a model with ``normal="hertz"``, or ``pair granular`` for a model
with ``tangential="linear_history"``: rolling and twisting resistance, parameters per pair of
types).

:func:`data_file_text` writes a :class:`gelgrain.granular.GranularState` as an ``atom_style
sphere`` data file (``id type diameter density x y z ix iy iz``, then ``Velocities``: ``id vx vy
vz wx wy wz``), every number as the shortest repr that reads back to the same float64; the box
is periodic in x and y, ``f`` in z with the state's z range. :func:`input_commands` gives the
commands of the same run: ``gran/hooke/history`` with the model's k_n, k_t, gamma_n, gamma_t,
mu (``newton off``, ``comm_modify vel yes``), ``fix nve/sphere``, ``fix gravity`` and ``fix
wall/gran hooke/history ... zplane`` for the floor and a ceiling. Only models LAMMPS's
classic style can say are accepted: one set of parameters for every pair of types and the
walls, no rolling resistance, torque arm R. A model with ``tangential="linear_history"`` and
``contact_torque=True`` (the lever arm of ``pair granular``) is written as ``pair_style
granular`` with a ``pair_coeff`` per pair of types (``hooke k_n gamma_n damping
mass_velocity tangential linear_history k_t gamma_t/gamma_n mu``, then ``rolling sds``,
``twisting sds`` or ``twisting marshall`` where on) and ``fix wall/gran granular`` for the
walls (one set for every type); Hooke only. The coated pairs' well (``k_att``, ``r_c``) is
``pair_style hybrid/overlay`` of that style with ``lepton/sphere``: ``0.5 k_att (r - s)^2``
for ``s <= r < r_c s`` (:func:`gelgrain.io.lammps.pair_expression` without its repulsion);
bond states (``bond_lifetime``) have no LAMMPS form.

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
    for name, col in (("k_roll", _kg.KR), ("gamma_roll", _kg.GR), ("k_twist", _kg.KTW),
                      ("gamma_twist", _kg.GTW)):
        if np.any(pair[:, col] != 0) or np.any(wall[:, col] != 0):
            raise ValueError(f"model.{name}: got a nonzero value; gran/hooke/history has no "
                             "rolling or twisting resistance (tangential='linear_history' "
                             "and contact_torque=True give the pair granular deck)")
    if model.twisting != "sds":
        raise ValueError("model.twisting: got 'marshall'; gran/hooke/history has no twisting")
    return tuple(float(v) for v in rows[0, :5])


def _granular_coeff(row, twisting) -> str:
    """The ``pair granular`` coefficients of a row of the parameter tables."""
    kn, kt, gn, gt, mu = (float(row[c]) for c in (_kg.KN, _kg.KT, _kg.GN, _kg.GT, _kg.MU))
    if gn == 0.0 and gt != 0.0:
        raise ValueError("model: got gamma_t > 0 with gamma_n = 0; pair granular sets the "
                         "tangential damping as a multiple of the normal one")
    words = [f"hooke {_g(kn)} {_g(gn)} damping mass_velocity tangential linear_history "
             f"{_g(kt)} {_g(gt / gn if gn else 0.0)} {_g(mu)}"]
    if row[_kg.KR] > 0.0 or row[_kg.GR] > 0.0:
        words.append(f"rolling sds {_g(row[_kg.KR])} {_g(row[_kg.GR])} {_g(row[_kg.MUR])}")
    if twisting == "marshall":
        words.append("twisting marshall")
    elif row[_kg.TWIST] != 0.0:
        words.append(f"twisting sds {_g(row[_kg.KTW])} {_g(row[_kg.GTW])} "
                     f"{_g(row[_kg.MUTW])}")
    return " ".join(words)


def granular_coefficients(model, state) -> tuple[list[str], str]:
    """(``pair_coeff`` lines per pair of types, the walls' coefficients) of ``model`` as
    LAMMPS ``pair granular`` / ``fix wall/gran granular``; ValueError naming what is not
    expressible."""
    if model.tangential != "linear_history":
        raise ValueError("model.tangential: got 'classic'; pair granular's history is "
                         "'linear_history' (the classic one is gran/hooke/history's)")
    if not model.contact_torque:
        raise ValueError("model.contact_torque: got False; pair granular's lever arm is "
                         "the contact point (contact_torque=True)")
    if model.normal != "hooke":
        raise ValueError("model.normal: got 'hertz'; the pair granular deck is written for "
                         "the Hooke normal only")
    if model.floor_tangential != "hooke":
        raise ValueError("model.floor_tangential: got 'lammps_contact_radius'; fix "
                         "wall/gran granular's linear_history has the unscaled k_t ('hooke')")
    pair, wall = model.tables(state.types, state.type_masses())
    s = len(state.types)
    if np.any(wall != wall[0]):
        raise ValueError("model: got wall parameters that differ between types "
                         "(floor_params or a restitution with unequal masses); fix wall/gran "
                         "takes one set")
    lines = [f"pair_coeff {a + 1} {b + 1} {_granular_coeff(pair[a * s + b], model.twisting)}"
             for a in range(s) for b in range(a, s)]
    return lines, _granular_coeff(wall[0], model.twisting)


def well_coefficients(model, state) -> tuple[list[str], float]:
    """(``pair_coeff ... lepton/sphere`` lines of the pairs of types with a well, the largest
    cutoff) for ``pair_style hybrid/overlay``; no lines without wells. The cutoff of a pair
    is r_c times the sum of the two types' largest radii (a hair more, so that r = r_c s is
    inside it)."""
    if model.bond_lifetime is not None:
        raise ValueError("model.bond_lifetime: got a bond lifetime; LAMMPS has no bond "
                         "states for the well (None: the well acts whenever s <= r < r_c s)")
    from .lammps import pair_expression

    pair, _ = model.tables(state.types, state.type_masses())
    s = len(state.types)
    dmax = float(state.diameters.max()) if state.n else 1.0
    rmax = [0.5 * float(state.diameters[state.typeid == a].max())
            if np.any(state.typeid == a) else 0.5 * dmax for a in range(s)]
    lines = []
    cut_max = 0.0
    for a in range(s):
        for b in range(a, s):
            row = pair[a * s + b]
            if row[_kg.KA] > 0.0:
                cut = float(row[_kg.RC]) * (rmax[a] + rmax[b]) * (1.0 + 1e-12)
                cut_max = max(cut_max, cut)
                # the well alone: the repulsion (k = 0) is the granular style's
                expr = pair_expression(0.0, float(row[_kg.KA]), float(row[_kg.RC]), False)
                lines.append(f'pair_coeff {a + 1} {b + 1} lepton/sphere "{expr}" {_g(cut)}')
    return lines, cut_max


def input_commands(model, state, data_path, *, dt: float, n_steps: int, gravity: float = 0.0,
                   floor: float | None = None, ceiling: float | None = None,
                   skin: float = 0.3) -> list[str]:
    """The LAMMPS commands of ``granular.run(state, model, dt, n_steps, gravity=(0, 0,
    -gravity), floor=floor, walls=[Wall((0, 0, ceiling), (0, 0, -1))], skin=skin)`` reading
    ``data_path`` (the floor and the ceiling are LAMMPS's ``zplane lo hi``, which lets a
    grain touch the nearer of the two only: keep them more than a diameter apart)."""
    wells, cut = well_coefficients(model, state)
    # with wells, hybrid/overlay of the contact style and lepton/sphere: each pair_coeff
    # names its style
    if model.tangential == "linear_history":
        pair_lines, coeffs = granular_coefficients(model, state)
        style = "granular"
        head = "granular"
        named = "granular " if wells else ""
        pair_cmds = [ln.replace(" hooke ", f" {named}hooke ", 1) for ln in pair_lines]
    else:
        kn, kt, gn, gt, mu = classic_coefficients(model, state)
        coeffs = f"{_g(kn)} {_g(kt)} {_g(gn)} {_g(gt)} {_g(mu)} 1"
        style = "hertz/history" if model.normal == "hertz" else "hooke/history"
        head = f"gran/{style} {coeffs}"
        pair_cmds = [f"pair_coeff * * gran/{style}" if wells else "pair_coeff * *"]
    if wells:
        pair_cmds = [f"pair_style hybrid/overlay {head} lepton/sphere {_g(cut)}", *pair_cmds,
                     *wells]
    else:
        pair_cmds = [f"pair_style {head}", *pair_cmds]
    cmds = ["units lj", "atom_style sphere", "atom_modify map array", "boundary p p f",
            "comm_modify vel yes", "newton off", f"read_data {data_path}", *pair_cmds,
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

    # refuses a model LAMMPS cannot say
    well_coefficients(model, state)
    if model.tangential == "linear_history":
        granular_coefficients(model, state)
    else:
        classic_coefficients(model, state)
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
