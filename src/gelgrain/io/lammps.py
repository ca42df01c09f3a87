"""Export a packing and the exact gelgrain model to LAMMPS (data file + input deck).

One system too large for one machine runs in LAMMPS with MPI domain decomposition. The export
writes, into a directory:

* ``packing.data``: ``atom_style sphere`` data file (``id type diameter density x y z ix iy iz``),
  every number with 17 significant digits (exact float64 round trip). Atom types are the
  packing's type names in order (type 1 = ``uncoated``, type 2 = ``coated`` by default); the
  density makes every mass 1, like gelgrain's FIRE. A tilted box gets its ``xy xz yz`` line
  (LAMMPS tilts are lengths: ``xy_lammps = xy Ly``, ``xz_lammps = xz Lz``, ``yz_lammps = yz Lz``).
* ``model.lmp``: units, box, ``pair_style lepton/sphere`` with one ``pair_coeff`` per type
  pair giving the harmonic repulsion ``0.5*k*(radi+radj-r)^2*step(radi+radj-r)`` for every
  pair plus the attractive well ``0.5*k_att*(r-s)^2`` for ``s <= r < r_c s`` where the type
  pair attracts (coated-coated by default; with ``shift_well`` the constant offset too), the
  neighbour settings and the thermo output (total ``pe``, ``thermo_modify norm no``).
* ``in.minimize.lmp``: includes ``model.lmp`` and minimises with ``min_style fire`` (LAMMPS's
  FIRE 2.0) to ``max_i |F_i| < ftol`` (``min_modify norm max``, gelgrain's criterion), then
  writes ``final.data`` and ``final.dump`` (id type x y z fx fy fz).

Run it with the PyPI wheel (``pip install "lammps[mpi]"``; its MPI library sits in
``<venv>/lib``, hence the ``LD_LIBRARY_PATH``)::

    cd DIR
    LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 lmp -in in.minimize.lmp -var ftol 1e-10

or with any LAMMPS built with the LEPTON package (``mpirun -np 256 lmp_mpi -in in.minimize.lmp``
on a cluster). Variables ``data``, ``ftol``, ``maxiter``, ``maxeval`` and ``dt`` can be set
with ``-var NAME VALUE``. ``pair_style lepton/sphere`` needs a recent LAMMPS (tested: the
22Jul2025 PyPI wheel, lammps 2025.7.22.4.0).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .._validate import check_int, check_real
from .._version import __version__
from ..packing import Packing, from_system
from ..potentials import Harmonic
from .atomic import atomic_write

DATA_NAME = "packing.data"
MODEL_NAME = "model.lmp"
MINIMIZE_NAME = "in.minimize.lmp"


def _g(x: float) -> str:
    """Shortest exact text of a float64 (round trips)."""
    return repr(float(x))


def lammps_box(packing: Packing) -> tuple[tuple[float, float], tuple[float, float],
                                          tuple[float, float], tuple[float, float, float]]:
    """LAMMPS box bounds and tilts of a packing's box.

    gelgrain's primary cell is ``h @ s`` with fractional ``s`` in [-1/2, 1/2); LAMMPS's is
    ``origin + h @ s`` with ``s`` in [0, 1), so the origin is ``-h @ (1/2, 1/2, 1/2)``.

    Returns:
        ((xlo, xhi), (ylo, yhi), (zlo, zhi), (xy, xz, yz)) [length].
    """
    h = packing.box.to_matrix()
    origin = -h @ np.full(3, 0.5)
    b = packing.box
    lo_hi = tuple((float(origin[a]), float(origin[a] + L)) for a, L in
                  enumerate((b.Lx, b.Ly, b.Lz)))
    tilts = (float(h[0, 1]), float(h[0, 2]), float(h[1, 2]))
    return lo_hi[0], lo_hi[1], lo_hi[2], tilts


def data_file_text(packing: Packing) -> str:
    """Text of the LAMMPS ``atom_style sphere`` data file of ``packing``."""
    p = from_system(packing)
    (xlo, xhi), (ylo, yhi), (zlo, zhi), (xy, xz, yz) = lammps_box(p)
    lines = [
        f"LAMMPS data file written by gelgrain {__version__} (atom types: "
        + ", ".join(f"{i + 1} = {t}" for i, t in enumerate(p.types)) + ")",
        "",
        f"{p.n} atoms",
        f"{len(p.types)} atom types",
        "",
        f"{_g(xlo)} {_g(xhi)} xlo xhi",
        f"{_g(ylo)} {_g(yhi)} ylo yhi",
        f"{_g(zlo)} {_g(zhi)} zlo zhi",
    ]
    if not p.box.is_orthorhombic:
        lines.append(f"{_g(xy)} {_g(xz)} {_g(yz)} xy xz yz")
    lines += ["", "Atoms # sphere", ""]
    d = p.diameters
    rho = 6.0 / (np.pi * d**3)  # mass = rho * pi/6 d^3 = 1
    for i in range(p.n):
        x, y, z = p.positions[i]
        ix, iy, iz = p.images[i]
        lines.append(f"{i + 1} {int(p.typeid[i]) + 1} {_g(d[i])} {_g(rho[i])} "
                     f"{_g(x)} {_g(y)} {_g(z)} {int(ix)} {int(iy)} {int(iz)}")
    return "\n".join(lines) + "\n"


def pair_expression(k: float, k_att: float, rc: float, shift: bool) -> str:
    """Lepton expression of one type pair's energy u(r) [energy] (``s = radi + radj``).

    Args:
        k (float): repulsive stiffness [energy/length^2].
        k_att (float): well stiffness [energy/length^2] (0: no well).
        rc (float): well range as a multiple of s [dimensionless].
        shift (bool): subtract the well's energy at r_c inside the range (``shift_well``).
    """
    expr = f"0.5*{_g(k)}*(s-r)^2*step(s-r)"
    if k_att > 0.0:
        expr += f"+0.5*{_g(k_att)}*(r-s)^2*step(r-s)*step({_g(rc)}*s-r)"
        if shift:
            expr += f"-0.5*{_g(k_att)}*(({_g(rc)}-1)*s)^2*step({_g(rc)}*s-r)"
    return expr + ";s=radi+radj"


def model_text(packing: Packing, potential: Harmonic | None = None, *, skin: float = 0.3,
               data_name: str = DATA_NAME) -> str:
    """Text of ``model.lmp``: box, atoms, pair style with the exact model, neighbour, thermo.

    Args:
        packing (Packing): the configuration (its types and largest diameters per type set
            the pair cutoffs).
        potential (Harmonic): the model (default ``Harmonic()``).
        skin (float): neighbour-list skin [length].
        data_name (str): default data file name (variable ``data``).
    """
    p = from_system(packing)
    pot = potential or Harmonic()
    if not isinstance(pot, Harmonic):
        raise TypeError(f"potential: got {type(pot).__name__}; "
                        "expected gelgrain.potentials.Harmonic")
    kmat, kamat, rcmat = pot.matrices(p.types)
    ntypes = len(p.types)
    dmax = float(p.diameters.max()) if p.n else 1.0
    rmax = np.full(ntypes, 0.5 * dmax)
    for t in range(ntypes):
        sel = p.typeid == t
        if np.any(sel):
            rmax[t] = 0.5 * float(p.diameters[sel].max())
    coeffs = []
    cut_global = 0.0
    margin = 1.0 + 1e-12
    for a in range(ntypes):
        for b in range(a, ntypes):
            ka = float(kamat[a, b])
            factor = float(rcmat[a, b]) if ka > 0 else 1.0
            cut = factor * (rmax[a] + rmax[b]) * margin
            cut_global = max(cut_global, cut)
            expr = pair_expression(float(kmat[a, b]), ka, float(rcmat[a, b]), pot.shift_well)
            coeffs.append(f'pair_coeff {a + 1} {b + 1} "{expr}" {_g(cut)}'
                          f"  # {p.types[a]}-{p.types[b]}")
    lines = [
        f"# gelgrain {__version__}: exact model of gelgrain.potentials.Harmonic(k={pot.k!r}, "
        f"k_att={pot.k_att!r}, rc={pot.rc!r}, shift_well={pot.shift_well!r})",
        "# reduced units: length = mean diameter, energy = k x length^2, every mass = 1",
        f"variable data index {data_name}",
        "units lj",
        "dimension 3",
        "boundary p p p",
        "atom_style sphere",
        "atom_modify map array",
        "read_data ${data}",
        f"pair_style lepton/sphere {_g(cut_global)}",
        *coeffs,
        f"neighbor {_g(skin)} bin",
        "neigh_modify delay 0 every 1 check yes",
        "thermo_style custom step pe press fmax fnorm",
        "thermo_modify norm no format float %.17g",
        "thermo 1000",
    ]
    return "\n".join(lines) + "\n"


def minimize_text(*, ftol: float = 1e-10, maxiter: int = 1_000_000, dt: float = 0.1,
                  model_name: str = MODEL_NAME) -> str:
    """Text of ``in.minimize.lmp``: include the model, FIRE to max |F_i| < ftol, write results.

    The FIRE settings mirror :class:`gelgrain.minimize.FireParams` (dt 0.1, dt_max 0.4,
    dt_min 0.002, N_delay 5, f_inc 1.1, f_dec 0.5, alpha 0.1, f_alpha 0.99).

    Args:
        ftol (float): force tolerance on max_i |F_i| [energy/length].
        maxiter (int): most FIRE iterations.
        dt (float): initial time step [time].
        model_name (str): the model file to include.
    """
    lines = [
        f"# gelgrain {__version__}: FIRE 2.0 minimisation of the exported packing",
        f"variable ftol index {_g(ftol)}",
        f"variable maxiter index {int(maxiter)}",
        f"variable maxeval index {int(maxiter) * 10}",
        f"variable dt index {_g(dt)}",
        f"include {model_name}",
        "timestep ${dt}",
        "min_style fire",
        "min_modify norm max integrator eulerimplicit tmax 4.0 tmin 0.02 delaystep 5 "
        "dtgrow 1.1 dtshrink 0.5 alpha0 0.1 alphashrink 0.99 halfstepback yes",
        "minimize 0.0 ${ftol} ${maxiter} ${maxeval}",
        "write_data final.data",
        "write_dump all custom final.dump id type x y z fx fy fz modify format float %.17g "
        "sort id",
    ]
    return "\n".join(lines) + "\n"


def export_lammps(system, directory, potential: Harmonic | None = None, *, ftol: float = 1e-10,
                  maxiter: int = 1_000_000, skin: float = 0.3) -> dict[str, Path]:
    """Write ``packing.data``, ``model.lmp`` and ``in.minimize.lmp`` into ``directory``.

    Args:
        system: a Packing (or anything :func:`gelgrain.packing.from_system` accepts).
        directory: output directory (created if missing).
        potential (Harmonic): the model (default ``Harmonic()``: k = 1, k_att = 0.1, r_c = 1.05).
        ftol (float): FIRE force tolerance on max_i |F_i| [energy/length].
        maxiter (int): most FIRE iterations.
        skin (float): neighbour-list skin [length].

    Returns:
        dict with the paths under keys ``"data"``, ``"model"``, ``"minimize"``.

    Example (shell)::

        gelgrain export-lammps packing.gsd lmp/
        cd lmp && LD_LIBRARY_PATH=$VIRTUAL_ENV/lib mpirun -np 8 lmp -in in.minimize.lmp
    """
    p = from_system(system)
    ftol = check_real(ftol, "ftol", low=0.0)
    maxiter = check_int(maxiter, "maxiter", low=0)
    skin = check_real(skin, "skin", low=0.0)
    if p.n == 0:
        raise ValueError("system: 0 particles; expected a packing with at least one grain")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    texts = {
        "data": (DATA_NAME, data_file_text(p)),
        "model": (MODEL_NAME, model_text(p, potential, skin=skin)),
        "minimize": (MINIMIZE_NAME, minimize_text(ftol=ftol, maxiter=maxiter)),
    }
    paths = {}
    for key, (name, text) in texts.items():
        path = out / name
        with atomic_write(path) as tmp:
            tmp.write_text(text)
        paths[key] = path
    return paths
