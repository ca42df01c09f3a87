"""Linear elasticity of a packing in a periodic box: affine minus non-affine (Lutsko) moduli.

For a homogeneous deformation F = I + e with a symmetric strain e (Voigt components e_I,
engineering shears e_4 = 2 e_yz, e_5 = 2 e_xz, e_6 = 2 e_xy), the energy of the relaxed
packing is, to second order,

.. math::

    U(e) / V = U_0 / V + \\sigma^0_I e_I + \\tfrac12 C_{IJ} e_I e_J, \\qquad
    C = \\frac{1}{V}\\left(A - \\Xi^T H^{+} \\Xi\\right),

with H the Hessian d2U/dR dR, Xi = -d2U/dR de the force on the particles per unit affine
strain, and A = d2U/de2 the affine term: the Born term plus the prestress term that the linear
(symmetric) strain parametrisation gives (Lutsko, J. Appl. Phys. 65, 2991 (1989),
doi:10.1063/1.342716; Maloney and Lemaitre, PRE 74, 016118 (2006),
doi:10.1103/PhysRevE.74.016118). This C is the quantity that JAX MD's
``elasticity.athermal_moduli`` returns (in tensor form) and is symmetric. It is positive
semidefinite for a stress-free network; with prestress, a packing that is stable at fixed box
can still be unstable to one box shear (Dagois-Bohy et al., PRL 109, 095703 (2012)), and C, B
then have a negative direction of the order of the pressure.

What a stress measurement gives is the change of the Cauchy stress (tension positive) under
the strain, the stress-strain coefficients B (Wallace's B):

.. math::

    \\Delta\\sigma = C : e + \\tfrac12 (e \\sigma^0 + \\sigma^0 e) - \\mathrm{tr}(e)\\, \\sigma^0,

which equals C for a stress-free network and, for an isotropic pressure p, adds
p (delta_ab delta_cd - (delta_ac delta_bd + delta_ad delta_bc)/2). The moduli (bulk K, shear G,
Young's E, Poisson ratio) are taken from B, so they are what a quasi-static strain test
measures (:func:`strain_and_relax` does that test with FIRE).

Two modes:

* ``"interactions"``: the engine's pair interaction (:class:`~gelgrain.potentials.Harmonic`:
  repulsion plus the coated well), with its prestress.
* ``"network"``: a spring network, each bond a spring of stiffness k at its current length
  (rest length = current length, no prestress): the coated bond network by default.

Limits: the result is the strain -> 0 limit at a mechanical equilibrium (check
``info["max_force"]``). Harmonic contacts change stiffness at r = s and the well's force
jumps at r = r_c s, so a finite strain that opens or closes a pair (gaps of the order of the
strain) responds non-linearly; for the N = 500 test packings a strain of 1e-6 stays linear to
about 1e-4.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._kernels import hessian as _kh
from .._kernels.graph import strip_low_degree
from .._validate import check_int, check_real, convert_array
from .._version import __version__
from ..box import Box
from ..minimize import MinimizeResult, fire
from ..neighbors import pairs
from ..packing import Packing, from_system
from ..potentials import Harmonic
from ..potentials import stress as _stress

VOIGT = ("xx", "yy", "zz", "yz", "xz", "xy")
_VOIGT_IDX = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
MODES = ("interactions", "network")
BOND_SETS = ("coated", "contacts", "interacting")


# --------------------------------------------------------------------------- Voigt helpers
def voigt_to_strain(e) -> np.ndarray:
    """Symmetric strain tensor (3, 3) from Voigt components with engineering shears.

    Args:
        e: (6,) ``[e_xx, e_yy, e_zz, 2 e_yz, 2 e_xz, 2 e_xy]`` [dimensionless].
    """
    e = convert_array(e, "strain_voigt", (6,))
    return np.array([[e[0], 0.5 * e[5], 0.5 * e[4]],
                     [0.5 * e[5], e[1], 0.5 * e[3]],
                     [0.5 * e[4], 0.5 * e[3], e[2]]])


def tensor_to_voigt(t) -> np.ndarray:
    """Voigt vector ``[t_xx, t_yy, t_zz, t_yz, t_xz, t_xy]`` (6,) of a stress-like tensor (3, 3)
    (no factor 2: stresses, not strains)."""
    t = convert_array(t, "tensor", (3, 3))
    return np.array([t[a, b] for a, b in _VOIGT_IDX])


def stress_strain_coefficients(c, sigma0) -> np.ndarray:
    """B (6, 6) from the energy moduli C (6, 6) and the Cauchy prestress sigma0 (3, 3).

    B_IJ is the change of the Cauchy stress component I per unit Voigt strain J:
    Delta sigma = C:e + (e sigma0 + sigma0 e)/2 - tr(e) sigma0 [energy/length^3].
    """
    c = convert_array(c, "c", (6, 6))
    s0 = convert_array(sigma0, "sigma0", (3, 3))
    b = c.copy()
    for jj in range(6):
        e = np.zeros(6)
        e[jj] = 1.0
        eps = voigt_to_strain(e)
        d = 0.5 * (eps @ s0 + s0 @ eps) - np.trace(eps) * s0
        b[:, jj] += tensor_to_voigt(d)
    return b


def isotropic_moduli(b) -> dict:
    """Bulk, shear (Voigt average), Young's and Poisson from a Voigt 6x6 stiffness.

    K = (1/9) sum_{I,J<=3} B_IJ (exact response to a uniform dilation);
    G = [(B11 + B22 + B33) - (B12 + B13 + B23) + 3 (B44 + B55 + B66)] / 15 (Voigt average, the
    isotropic projection of B, off-diagonal terms symmetrised);
    E = 9 K G / (3 K + G); nu = (3 K - 2 G) / (2 (3 K + G)); E_z = 1 / S_33 with S the
    pseudo-inverse of B (floppy shear directions that do not couple to zz do not matter).
    """
    b = convert_array(b, "b", (6, 6))
    bs = 0.5 * (b + b.T)
    k = float(np.sum(bs[:3, :3]) / 9.0)
    g = float((np.trace(bs[:3, :3]) - (bs[0, 1] + bs[0, 2] + bs[1, 2])
               + 3.0 * np.trace(bs[3:, 3:])) / 15.0)
    den = 3.0 * k + g
    e_iso = 9.0 * k * g / den if den != 0 else 0.0
    nu = (3.0 * k - 2.0 * g) / (2.0 * den) if den != 0 else float("nan")
    s = np.linalg.pinv(b, rcond=1e-10)
    ez = 1.0 / s[2, 2] if s[2, 2] > 0 else 0.0
    return {"bulk_modulus": k, "shear_modulus": g, "youngs_modulus": float(e_iso),
            "poisson_ratio": float(nu), "youngs_modulus_z": float(ez)}


# --------------------------------------------------------------------------- pair lists
@dataclass(frozen=True)
class _PairData:
    i: np.ndarray
    j: np.ndarray
    vec: np.ndarray
    dist: np.ndarray
    du: np.ndarray
    d2u: np.ndarray


def _interaction_pairs(p: Packing, potential: Harmonic) -> _PairData:
    kmat, kamat, rcmat = potential.matrices(p.types)
    pr = pairs(p, factor=potential.cutoff_factor(p))
    du, d2u = _kh.pair_derivatives(pr.i, pr.j, pr.distances, pr.contact_distances, p.typeid,
                                   kmat, kamat, rcmat, bool(potential.shift_well))
    keep = (du != 0.0) | (d2u != 0.0)
    return _PairData(pr.i[keep], pr.j[keep], np.ascontiguousarray(pr.vectors[keep]),
                     pr.distances[keep], du[keep], d2u[keep])


def _network_pairs(p: Packing, potential: Harmonic, bonds, bond_images, stiffness,
                   bond_factor) -> _PairData:
    if isinstance(bonds, str):
        if bonds == "coated":
            factor = potential.rc if bond_factor is None else bond_factor
            pr = pairs(p, factor=factor)
            c = p.coated
            pr = pr.select(c[pr.i] & c[pr.j])
        elif bonds == "contacts":
            pr = pairs(p, factor=1.0 if bond_factor is None else bond_factor)
        else:  # interacting
            d = _interaction_pairs(p, potential)
            i, j, vec, dist = d.i, d.j, d.vec, d.dist
            pr = None
        if pr is not None:
            i, j, vec, dist = pr.i, pr.j, np.ascontiguousarray(pr.vectors), pr.distances
    else:
        bd = convert_array(bonds, "bonds", (None, 2), dtype=np.int64)
        if bd.size and (bd.min() < 0 or bd.max() >= p.n):
            raise ValueError(f"bonds: indices in [{bd.min()}, {bd.max()}]; expected 0..{p.n - 1}")
        i = np.ascontiguousarray(bd[:, 0])
        j = np.ascontiguousarray(bd[:, 1])
        raw = p.positions[j] - p.positions[i]
        if bond_images is None:
            vec = p.box.wrap(raw) if len(i) else raw
        else:
            img = convert_array(bond_images, "bond_images", (len(i), 3), dtype=np.int64)
            vec = raw + img @ p.box.to_matrix().T
        vec = np.ascontiguousarray(vec)
        dist = np.sqrt(np.einsum("ij,ij->i", vec, vec))
        if np.any(dist <= 0):
            raise ValueError("bonds: a bond has zero length; expected distinct positions")
    m = len(i)
    kk = np.asarray(stiffness, dtype=np.float64)
    if kk.ndim == 0:
        kk = np.full(m, float(kk))
    elif kk.shape != (m,):
        raise ValueError(f"stiffness: shape {kk.shape}; expected a scalar or ({m},), one value "
                         "per bond")
    if not np.all(np.isfinite(kk)) or np.any(kk < 0):
        raise ValueError("stiffness: expected finite values >= 0 [energy/length^2]")
    return _PairData(i, j, vec, dist, np.zeros(m), np.ascontiguousarray(kk))


# --------------------------------------------------------------------------- public API
def hessian(system, potential: Harmonic | None = None) -> sp.csr_matrix:
    """Sparse Hessian d2U/dR dR (3N, 3N) [energy/length^2] of the engine's interaction.

    Row 3 i + a is particle i, Cartesian component a. Pairs across the periodic boundary use the
    minimum image.
    """
    p = from_system(system)
    potential = potential or Harmonic()
    d = _interaction_pairs(p, potential)
    rows, cols, vals, *_ = _kh.assemble(p.n, d.i, d.j, d.vec, d.dist, d.du, d.d2u)
    return sp.csr_matrix((vals, (rows, cols)), shape=(3 * p.n, 3 * p.n))


class Elasticity:
    """Elastic tensor and moduli of a packing from the Hessian (affine minus non-affine).

    Args:
        mode (str): ``"interactions"`` (the pair potential, with prestress) or ``"network"``
            (springs at rest length, no prestress).
        potential (Harmonic): the interaction (default ``Harmonic()``); in network mode it only
            gives r_c for ``bonds="coated"``.
        bonds: network mode only: ``"coated"`` (coated-coated pairs with r < r_c s, default),
            ``"contacts"`` (pairs with r < s), ``"interacting"`` (every pair the potential
            couples), or an (M, 2) int array of bonds.
        bond_images: (M, 3) int, images of explicit bonds: the bond vector is
            r_j + h @ image - r_i (default: minimum image).
        stiffness: spring constant(s) of the network [energy/length^2], scalar or (M,).
        bond_factor (float): contact criterion of ``"coated"``/``"contacts"`` as a multiple of
            s [dimensionless] (default r_c and 1).
        rattlers (str): ``"keep"`` (default) keeps every grain that has an interacting pair
            (grains without any are left out); floppy modes, e.g. of grains with fewer than 4
            contacts, are then handled by the tether: at a converged minimum the strain does
            not drive them (their coupling is of the order of the residual force), so they do
            not change C. ``"remove"`` also strips, iteratively, grains with fewer than 4
            interacting pairs (exact for a stress-free network with non-degenerate bonds; the
            prestress they carry is dropped).
        tether (float): regularisation of the non-affine solve, (H + mu I) x = Xi with
            mu = tether x (mean diagonal of H) [dimensionless]. It removes the 3 translations
            and floppy modes; it changes C by a relative amount of order tether / (lowest
            non-zero eigenvalue / mean diagonal), i.e. < 1e-5 for the default 1e-10 unless the
            packing has modes softer than 1e-5 of the contact stiffness.
        solver (str): ``"cg"`` (block-Jacobi preconditioned conjugate gradients, one strain at
            a time, default) or ``"direct"`` (sparse LU of H + mu I; for N up to a few 10^3).
        tol (float): relative residual of CG [dimensionless].
        maxiter (int): CG iteration cap (default 20 x 3N).

    Example::

        >>> el = Elasticity("network", bonds="contacts").compute(packing)  # doctest: +SKIP
        >>> el.shear_modulus, el.bulk_modulus                              # doctest: +SKIP
    """

    def __init__(self, mode: str = "interactions", potential: Harmonic | None = None, *,
                 bonds="coated", bond_images=None, stiffness=1.0, bond_factor=None,
                 rattlers: str = "keep", tether: float = 1e-10, solver: str = "cg",
                 tol: float = 1e-10, maxiter: int | None = None):
        if mode not in MODES:
            raise ValueError(f"mode: got {mode!r}; expected one of {MODES}")
        self.mode = mode
        if potential is not None and not isinstance(potential, Harmonic):
            raise TypeError(f"potential: got {type(potential).__name__}; expected "
                            "gelgrain.potentials.Harmonic")
        self.potential = potential or Harmonic()
        if isinstance(bonds, str) and bonds not in BOND_SETS:
            raise ValueError(f"bonds: got {bonds!r}; expected one of {BOND_SETS} or an (M, 2) "
                             "array of indices")
        self.bonds = bonds
        self.bond_images = bond_images
        self.stiffness = stiffness
        self.bond_factor = (None if bond_factor is None
                            else check_real(bond_factor, "bond_factor", low=0.0, low_open=True))
        if rattlers not in ("remove", "keep"):
            raise ValueError(f"rattlers: got {rattlers!r}; expected 'remove' or 'keep'")
        self.rattlers = rattlers
        self.tether = check_real(tether, "tether", low=0.0)
        if solver not in ("cg", "direct"):
            raise ValueError(f"solver: got {solver!r}; expected 'cg' or 'direct'")
        self.solver = solver
        self.tol = check_real(tol, "tol", low=0.0, high=1.0, low_open=True)
        self.maxiter = None if maxiter is None else check_int(maxiter, "maxiter", low=1)
        self._res = None

    def __repr__(self) -> str:
        return (f"gelgrain.analysis.elasticity.Elasticity(mode={self.mode!r}, "
                f"potential={self.potential!r}, bonds={self.bonds!r}, "
                f"stiffness={self.stiffness!r}, bond_factor={self.bond_factor!r}, "
                f"rattlers={self.rattlers!r}, tether={self.tether!r}, solver={self.solver!r}, "
                f"tol={self.tol!r}, maxiter={self.maxiter!r})")

    # ------------------------------------------------------------------ compute
    def compute(self, system) -> Elasticity:
        """Compute the elastic tensor of ``system`` (a Packing, gsd frame or (box, positions))."""
        t0 = time.perf_counter()
        p = from_system(system)
        if self.mode == "interactions":
            d = _interaction_pairs(p, self.potential)
        else:
            d = _network_pairs(p, self.potential, self.bonds, self.bond_images, self.stiffness,
                               self.bond_factor)
        n = p.n
        # per-particle residual force (equilibrium check)
        f = np.zeros((n, 3))
        if len(d.i):
            fp = (d.du / d.dist)[:, None] * d.vec  # force on i from j is +u' n
            np.add.at(f, d.i, fp)
            np.add.at(f, d.j, -fp)
        fmax = float(np.sqrt(np.max(np.einsum("ij,ij->i", f, f)))) if n else 0.0
        if self.rattlers == "remove" and len(d.i):
            alive = strip_low_degree(n, d.i, d.j, 4)
        else:
            alive = np.ones(n, bool)
            if len(d.i):
                deg = np.bincount(d.i, minlength=n) + np.bincount(d.j, minlength=n)
                alive = deg > 0
            else:
                alive[:] = False
        keep = alive[d.i] & alive[d.j]
        newid = -np.ones(n, np.int64)
        nk = int(alive.sum())
        newid[alive] = np.arange(nk)
        i = np.ascontiguousarray(newid[d.i[keep]])
        j = np.ascontiguousarray(newid[d.j[keep]])
        vec = np.ascontiguousarray(d.vec[keep])
        rows, cols, vals, xi, affine, w = _kh.assemble(
            nk, i, j, vec, np.ascontiguousarray(d.dist[keep]),
            np.ascontiguousarray(d.du[keep]), np.ascontiguousarray(d.d2u[keep]))
        vol = p.box.volume
        t1 = time.perf_counter()
        x, info = self._solve(nk, rows, cols, vals, xi)
        t2 = time.perf_counter()
        nonaffine = xi.T @ x if nk else np.zeros((6, 6))
        nonaffine = 0.5 * (nonaffine + nonaffine.T)
        c = (affine - nonaffine) / vol
        c = 0.5 * (c + c.T)
        sigma0 = w / vol
        b = stress_strain_coefficients(c, sigma0)
        disp = np.zeros((n, 3, 6))
        if nk:
            disp[alive] = x.reshape(nk, 3, 6)
        info.update({"n_pairs": int(keep.sum()), "n_particles": nk, "max_force": fmax,
                     "assembly_s": t1 - t0, "solve_s": t2 - t1,
                     "total_s": time.perf_counter() - t0})
        self._res = {"c": c, "b": b, "affine": affine / vol, "nonaffine": nonaffine / vol,
                     "sigma0": sigma0, "alive": alive, "disp": disp, "info": info,
                     "moduli": isotropic_moduli(b)}
        return self

    def _solve(self, nk, rows, cols, vals, xi):
        info = {"solver": self.solver, "iterations": [], "residuals": []}
        if nk == 0:
            info["mu"] = 0.0
            return np.zeros((0, 6)), info
        dim = 3 * nk
        h = sp.csr_matrix((vals, (rows, cols)), shape=(dim, dim))
        mean_diag = float(np.mean(np.abs(h.diagonal())))
        mu = self.tether * (mean_diag if mean_diag > 0 else 1.0)
        info["mu"] = mu
        a = h + mu * sp.identity(dim, format="csr") if mu > 0 else h
        rhs = xi.copy()
        # remove the (round-off) component along the three uniform translations
        rhs -= rhs.reshape(nk, 3, 6).mean(axis=0)[None].repeat(nk, 0).reshape(dim, 6)
        x = np.zeros((dim, 6))
        if self.solver == "direct":
            # a is symmetric (H + mu I): a symmetric fill-reducing ordering with diagonal
            # pivots preferred. On a 28503-DOF network Hessian of the rigidity study: 14 s,
            # 41e6 factor entries, against 54 s with the default COLAMD column ordering, same
            # residual (~1e-11)
            lu = spla.splu(a.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01,
                           options={"SymmetricMode": True})
            x = lu.solve(rhs)
            for s in range(6):
                bn = np.linalg.norm(rhs[:, s])
                info["residuals"].append(float(np.linalg.norm(a @ x[:, s] - rhs[:, s])
                                               / bn) if bn > 0 else 0.0)
            return x, info
        blocks = _kh.block_jacobi(nk, rows, cols, vals, mu)
        maxiter = self.maxiter or 20 * dim
        x, its, conv = _block_pcg(a, rhs, blocks, self.tol, maxiter)
        bn = np.linalg.norm(rhs, axis=0)
        res = np.linalg.norm(a @ x - rhs, axis=0) / np.where(bn > 0, bn, 1.0)
        info["iterations"] = [int(v) for v in its]
        info["residuals"] = [float(v) for v in res]
        for s in range(6):
            if not conv[s] and res[s] > 1e3 * self.tol:
                import warnings

                warnings.warn(f"Elasticity: CG did not converge for strain {VOIGT[s]} "
                              f"(relative residual {res[s]:.2e} after {its[s]} iterations)",
                              RuntimeWarning, stacklevel=3)
        return x, info

    # ------------------------------------------------------------------ results
    def _get(self, key):
        if self._res is None:
            raise AttributeError("Elasticity: call compute() first")
        return self._res[key]

    @property
    def elastic_tensor(self) -> np.ndarray:
        """C (6, 6) Voigt [energy/length^3]: (1/V) d2U/de2 of the relaxed packing (symmetric)."""
        return self._get("c").copy()

    @property
    def stiffness_tensor(self) -> np.ndarray:
        """B (6, 6) Voigt [energy/length^3]: change of the Cauchy stress per unit strain."""
        return self._get("b").copy()

    @property
    def compliance_tensor(self) -> np.ndarray:
        """S = pinv(B) (6, 6) [length^3/energy]."""
        return np.linalg.pinv(self._get("b"), rcond=1e-10)

    @property
    def affine_tensor(self) -> np.ndarray:
        """A / V (6, 6) [energy/length^3]: the affine (Born + prestress) part of C."""
        return self._get("affine").copy()

    @property
    def nonaffine_tensor(self) -> np.ndarray:
        """Xi^T H^+ Xi / V (6, 6) [energy/length^3]: the non-affine relaxation part of C."""
        return self._get("nonaffine").copy()

    @property
    def prestress(self) -> np.ndarray:
        """Cauchy stress of the undeformed packing (3, 3) [energy/length^3], tension positive
        (``-gelgrain.potentials.stress``)."""
        return self._get("sigma0").copy()

    @property
    def nonaffine_displacements(self) -> np.ndarray:
        """(N, 3, 6) displacement of each grain per unit Voigt strain [length] (zero for removed
        rattlers): u = H^+ Xi e."""
        return self._get("disp").copy()

    @property
    def rattler_mask(self) -> np.ndarray:
        """(N,) bool: grains left out of the calculation."""
        return ~self._get("alive")

    @property
    def info(self) -> dict:
        """Solver diagnostics: iterations, relative residuals, mu, pairs, timings, max_force."""
        return dict(self._get("info"))

    @property
    def bulk_modulus(self) -> float:
        """K = (1/9) sum_{I,J <= 3} B_IJ [energy/length^3]."""
        return self._get("moduli")["bulk_modulus"]

    @property
    def shear_modulus(self) -> float:
        """G, Voigt average of B over shear (isotropic projection) [energy/length^3]."""
        return self._get("moduli")["shear_modulus"]

    @property
    def youngs_modulus(self) -> float:
        """Isotropic estimate E = 9 K G / (3 K + G) [energy/length^3]."""
        return self._get("moduli")["youngs_modulus"]

    @property
    def youngs_modulus_z(self) -> float:
        """E_z = 1 / S_33 [energy/length^3]: uniaxial stress along z, other stresses zero."""
        return self._get("moduli")["youngs_modulus_z"]

    @property
    def poisson_ratio(self) -> float:
        """Isotropic estimate nu = (3 K - 2 G) / (2 (3 K + G)) [dimensionless]."""
        return self._get("moduli")["poisson_ratio"]

    def as_dict(self) -> dict:
        """Moduli, tensors (as lists), parameters and the gelgrain version (for JSON/CSV)."""
        out = dict(self._get("moduli"))
        out.update({"elastic_tensor": self.elastic_tensor.tolist(),
                    "stiffness_tensor": self.stiffness_tensor.tolist(),
                    "prestress": self.prestress.tolist(), "mode": self.mode,
                    "bonds": self.bonds if isinstance(self.bonds, str) else "explicit",
                    "rattlers": self.rattlers, "tether": self.tether, "solver": self.solver,
                    "tol": self.tol, "n_rattlers": int(self.rattler_mask.sum()),
                    "gelgrain_version": __version__})
        return out


def _block_pcg(a, b, blocks, tol, maxiter):
    """Preconditioned conjugate gradients for the columns of b (dim, k) at once.

    Each column runs its own CG recursion (its own step lengths); the columns share the sparse
    matrix-block product, which costs little more than one matrix-vector product. ``blocks``
    (n, 3, 3) is the block-Jacobi preconditioner. A column stops when its recursive residual
    is below tol * |b|.
    """
    n = blocks.shape[0]
    k = b.shape[1]

    def prec(r):
        return np.einsum("nab,nbk->nak", blocks, r.reshape(n, 3, k)).reshape(3 * n, k)

    bn = np.linalg.norm(b, axis=0)
    x = np.zeros_like(b)
    r = b.copy()
    z = prec(r)
    p = z.copy()
    rz = np.einsum("ij,ij->j", r, z)
    active = bn > 0
    its = np.zeros(k, np.int64)
    for _ in range(maxiter):
        if not active.any():
            break
        q = a @ p
        pq = np.einsum("ij,ij->j", p, q)
        alpha = np.where(active & (pq != 0), rz / np.where(pq != 0, pq, 1.0), 0.0)
        x += alpha * p
        r -= alpha * q
        its += active
        rn = np.linalg.norm(r, axis=0)
        active &= rn > tol * bn
        z = prec(r)
        rz_new = np.einsum("ij,ij->j", r, z)
        beta = np.where(active, rz_new / np.where(rz != 0, rz, 1.0), 0.0)
        rz = rz_new
        p = z + beta * p
    return x, its, ~active


# --------------------------------------------------------------------------- strain test
@dataclass(frozen=True)
class StrainResult:
    """Outcome of :func:`strain_and_relax`.

    Attributes:
        stress: (3, 3) pressure tensor of the strained, relaxed packing [energy/length^3],
            compression positive (``gelgrain.potentials.stress`` convention), expressed in the
            frame where the deformation is F = I + e (symmetric); Cauchy stress = -stress.
        packing: the strained, relaxed packing (in the rotated frame of its upper-triangular
            box).
        rotation: (3, 3) Q with F h = Q h' (h' the new box matrix); packing coordinates are
            Q^T F r.
        result: the FIRE :class:`~gelgrain.minimize.MinimizeResult` (None when relax=False).
    """

    stress: np.ndarray
    packing: Packing
    rotation: np.ndarray
    result: MinimizeResult | None


def strain_and_relax(packing, strain_voigt, potential: Harmonic | None = None, *,
                     ftol: float = 1e-12, max_steps: int = 1_000_000, variant: str = "fire2",
                     relax: bool = True) -> StrainResult:
    """Deform box and positions affinely by F = I + e, relax with FIRE, measure the stress.

    The deformed box F h is brought back to the upper-triangular form gelgrain's Box needs by a
    rigid rotation (QR decomposition, F h = Q h'); the stress is rotated back, so the result is
    the stress of the packing deformed by the symmetric F itself.

    Args:
        packing: the reference configuration (a Packing or anything from_system accepts).
        strain_voigt: (6,) ``[e_xx, e_yy, e_zz, 2 e_yz, 2 e_xz, 2 e_xy]`` [dimensionless].
        potential (Harmonic): the interaction (default ``Harmonic()``).
        ftol (float): FIRE force tolerance [energy/length].
        max_steps (int): FIRE step cap.
        variant (str): FIRE variant.
        relax (bool): False gives the affine (unrelaxed) stress.
    """
    p = from_system(packing)
    potential = potential or Harmonic()
    eps = voigt_to_strain(strain_voigt)
    fmat = np.eye(3) + eps
    hnew = fmat @ p.box.to_matrix()
    q, r = np.linalg.qr(hnew)
    sgn = np.sign(np.diag(r))
    sgn[sgn == 0] = 1.0
    q = q * sgn[None, :]
    r = sgn[:, None] * r
    r[np.tril_indices(3, -1)] = 0.0
    box = Box.from_box(r)
    pos = p.positions @ (q.T @ fmat).T
    s = p.replace(box=box, positions=pos)
    res = None
    if relax:
        s, res = fire(s, potential, ftol=ftol, max_steps=max_steps, variant=variant)
    st = _stress(s, potential)
    return StrainResult(q @ st @ q.T, s, q, res)


# --------------------------------------------------------------------------- Newton polish
@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`newton_relax`: ``converged`` (max |F| < ftol), ``iterations``,
    ``fmax`` [energy/length] after each iteration, ``energy`` [energy]."""

    converged: bool
    iterations: int
    fmax: tuple
    energy: float


def newton_relax(system, potential: Harmonic | None = None, *, ftol: float = 1e-12,
                 max_iter: int = 30, tol: float = 1e-12,
                 cg_maxiter: int = 5000) -> tuple[Packing, NewtonResult]:
    """Polish a nearly relaxed packing with damped Newton steps on the sparse Hessian.

    For piecewise-harmonic pair forces one step reaches the minimum of the current contact set,
    so a packing that FIRE brought to max |F| ~ 1e-8 gets to 1e-13 in a few steps. Each step
    solves (H + mu I) dx = F by block-Jacobi CG, with mu = (mean diagonal of H) x max(1e-10,
    max |F|) (Levenberg-Marquardt: it keeps floppy rattler modes from jumping and vanishes at
    convergence), and halves dx until max |F| decreases. Use FIRE first: far from a minimum the
    Hessian is indefinite and Newton steps are not descent steps.

    Args:
        system: the packing (not modified).
        potential (Harmonic): the interaction (default ``Harmonic()``).
        ftol (float): stop when max_i |F_i| < ftol [energy/length].
        max_iter (int): Newton iteration cap.
        tol (float): relative CG residual [dimensionless].
        cg_maxiter (int): CG iteration cap per Newton step (an inexact step is still accepted
            when it lowers max |F|).
    """
    from ..potentials import energy_and_forces

    p = from_system(system).copy()
    potential = potential or Harmonic()
    ftol = check_real(ftol, "ftol", low=0.0)
    max_iter = check_int(max_iter, "max_iter", low=0)
    cg_maxiter = check_int(cg_maxiter, "cg_maxiter", low=1)
    e, f = energy_and_forces(p, potential)
    fm = float(np.sqrt(np.max(np.einsum("ij,ij->i", f, f)))) if p.n else 0.0
    hist = [fm]
    it = 0
    while fm >= ftol and it < max_iter:
        it += 1
        d = _interaction_pairs(p, potential)
        rows, cols, vals, *_ = _kh.assemble(p.n, d.i, d.j, d.vec, d.dist, d.du, d.d2u)
        dim = 3 * p.n
        h = sp.csr_matrix((vals, (rows, cols)), shape=(dim, dim))
        md = float(np.mean(np.abs(h.diagonal()))) or 1.0
        mu = md * max(1e-10, fm)
        a = h + mu * sp.identity(dim, format="csr")
        blocks = _kh.block_jacobi(p.n, rows, cols, vals, mu)
        dx, _, _ = _block_pcg(a, f.reshape(dim, 1), blocks, tol, cg_maxiter)
        dx = dx.reshape(p.n, 3)
        step = 1.0
        while True:
            q = p.replace(positions=p.positions + step * dx)
            e2, f2 = energy_and_forces(q, potential)
            fm2 = float(np.sqrt(np.max(np.einsum("ij,ij->i", f2, f2))))
            if fm2 < fm or step < 1e-3:
                break
            step *= 0.5
        if fm2 >= fm:
            break
        p, e, f, fm = q, e2, f2, fm2
        hist.append(fm)
    p.metadata["energy"] = float(e)
    return p, NewtonResult(fm < ftol, it, tuple(hist), float(e))
