"""Frictional granular contacts with tangential history and their velocity Verlet integrator.

The contact law is LAMMPS's ``pair gran/hooke/history`` (and, for plane walls, ``fix wall/gran
hooke/history``), term by term and in its order of operations, so that forces can be checked
against LAMMPS to rounding. For a pair (i, j) with del = r_i - r_j, r = |del|, n = del / r,
overlap delta = r_i + r_j - r > 0, m_eff = m_i m_j / (m_i + m_j):

    F_n  = k_n delta n - m_eff gamma_n (v_ij . n) n             (v_ij = v_i - v_j)
    v_t  = v_ij - (v_ij . n) n - ((R_i w_i + R_j w_j) x n)     (relative velocity at contact)
    xi  += v_t dt, then xi -= (xi . n) n                        (history, in the tangent plane)
    F_t  = -k_t xi - m_eff gamma_t v_t, |F_t| <= mu |F_n . n|   (on slip xi is rescaled so
                                                                 that -k_t xi - m_eff gamma_t
                                                                 v_t is the capped force)

With the Hertz normal (LAMMPS ``pair gran/hertz/history``; column HERTZ = 1) F_n and F_t
above (springs and dashpots alike) are multiplied by the contact radius a = sqrt(delta R_i
R_j / (R_i + R_j)). The slip test and the rescaled history are then those of the law
without a (both sides of |F_t| <= mu |F_n| scale by a), so a is applied to the law's output,
contact by contact (:func:`pair_forces`). On walls a = sqrt(delta R_i).

Torques: tau_i = -l_i n x F_t, tau_j = -l_j n x F_t with lever arms l = R (LAMMPS's classic
styles; angular momentum then changes by (delta / r) del x F_t per contact) or l = R - delta/2
(the contact point, as LAMMPS ``pair granular``: angular momentum is conserved).

Rolling resistance (``k_r``, ``gamma_r``, ``mu_r``; LAMMPS ``rolling sds``, off where k_r =
gamma_r = 0) adds a torque from the rolling velocity R_eff (w_i - w_j) x n, R_eff = R_i R_j /
(R_i + R_j) (R_i on a wall), see :func:`_rolling`; twisting resistance (``k_tw``,
``gamma_tw``, ``mu_tw`` or Marshall's, column TWIST; LAMMPS ``twisting``) a torque along n
from the twist rate (w_i - w_j) . n, see :func:`_twisting`. With column TANG = 1 the
tangential history turns into the new tangent plane at constant length before it grows
(LAMMPS ``pair granular ... tangential linear_history``) instead of growing, then being
projected. Pairs of types with a well (k_att > 0,
typically coated-coated) attract with the engine's pair formula
(:func:`gelgrain._kernels.pair.pair_terms`: -k_att (r - s) for s <= r < r_c s) when not in
contact; in contact they are frictional as any other. With bond states (the simulated
tests' bond lifetime) a well pair bonds when it touches, loses the bond beyond r_c s and,
while stretched, with probability dt / tau per step (the counter-based hash
:func:`gelgrain._kernels.hashing.pair_uniform` of (seed, step, i, j), i < j the grains'
indices in the caller's order: independent of the list and of the engine's numbering), and
attracts only while bonded.

The engine renumbers the grains in cell order at every list build (:func:`rebuild`; the
caller keeps the permutation, ``ids``), so that a grain's neighbours lie near it in memory.
History lives per entry of the half list (``hist`` (M, NHIST), ``touch`` (M,)); a pair that stops
touching forgets it (its TOUCHING flag goes; the row is read only under the flag).
:func:`transfer_history` carries it from one list to the next by matching the pair {i, j}
through the renumbering (the half list lists each pair once, so the key is unique; a pair
listed the other way round has its tangential history negated: it is odd in (i, j), the
rolling and twisting history even). Parameters per pair of species are rows of a flat table
``params`` (S * S, NPARAM): k_n, k_t, gamma_n, gamma_t, mu, arm (0: radius, 1: contact
point), k_r, gamma_r, mu_r (rolling), k_att, r_c (the well), HERTZ (0: Hooke normal, 1:
Hertz), TANG, KTW, GTW, MUTW, TWIST (0: none, 1: sds, 2: Marshall), and for the walls' table
the column WALL_KT: 0 for the law above, 1 for the walls of LAMMPS 22 Jul 2025 (``fix wall/gran
hooke/history``, through its GranularModel classic path, scales the tangential spring by the
contact radius a = sqrt(delta R), and rescales the history on slip with the unscaled k_t; its
``pair gran/hooke/history`` does not).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR
from .box import wrap_positions_serial
from .cells import (
    _bin_particles,
    build_list,
    build_sorted_half,
    cell_grid,
    half_pairs_estimate,
    pair_rows,
    perpendicular_widths,
    shift_table,
    top_two,
)
from .hashing import pair_uniform
from .pair import chunk_bounds, pair_terms

KN = 0
KT = 1
GN = 2
GT = 3
MU = 4
ARM = 5
WALL_KT = 6
KR = 7
GR = 8
MUR = 9
KA = 10
RC = 11
HERTZ = 12
TANG = 13  # the tangential history's frame: 0 gran/hooke/history, 1 pair granular linear_history
KTW = 14  # twisting (sds): k_twist, gamma_twist, mu_twist
GTW = 15
MUTW = 16
TWIST = 17  # 0: no twisting, 1: sds, 2: marshall
NPARAM = 18
NHIST = 7  # tangential displacement (3), rolling displacement (3), twist angle (1)

NWALL = 15  # a wall's row: point, unit normal, velocity, angular velocity, a point of its axis

EPSILON = 1e-10  # LAMMPS gran_sub_mod's threshold for re-projecting the rolling history

TOUCHING = 1  # bits of an entry's ``touch``: in contact,
BONDED = 2  # and a coated pair's bond (with bond states)

INERTIA = 0.4  # I = 2/5 m R^2 (solid sphere; LAMMPS fix nve/sphere)

STATUS_LEFT_BOX = 4  # a grain left the allowed z range (the box is not periodic in z there)


LAW_BLOCK = 256  # contacts per pass of the contact law (its scratch stays in the L1 cache)
NLAW = 15  # scratch columns of a block


@njit(**NJIT_NP)
def pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start, nbr, code, t,
                hist, touch, dt, update, f, tq, rec, use_bonds, p_break, seed, step, r0, r1,
                jhi, fb, tb, rows, plist, seen, outl, ids):
    """Add the contact forces and torques of the pairs listed in rows ``r0`` .. ``r1`` to
    ``f``, ``tq`` (N, 3), those on grains j outside ``r0`` .. ``jhi`` (the second grain of a
    pair) to ``fb``, ``tb`` instead (a force chunk's buffers, see
    :func:`chunked_pair_forces`; each such j listed once in ``outl`` in the order first
    written, ``seen`` (N,) int8 its mark; ``r0`` = 0 and ``jhi`` = N for one chunk).
    ``ids`` (N,): each grain's index in the caller's order (the bonds' draws are keyed by it).

    ``start``, ``nbr``, ``code``: a half CSR list (image codes, shift table ``t``), ``rows``
    (M,) the row of each entry (:func:`gelgrain._kernels.cells.pair_rows`), ``plist`` (M,)
    scratch. ``hist`` (M, 3) and ``touch`` (M,) are the list entries' history, updated in
    place (``update`` False: the forces of the current history, LAMMPS's setup pass). ``rec``
    (M, 3) or (0, 3): where it has a row per entry, the force on i of each entry (0 where not
    touching). ``use_bonds``: bond states on the well pairs (bit BONDED of ``touch``, see the
    module doc), broken at probability ``p_break`` per step while stretched, by the hash of
    (``seed``, ``step``, i, j) of the caller's indices. Returns (contacts, the number of grains
    in ``outl``).

    Most entries of a list with a skin are not in contact, and a contact's law is a long
    chain of dependent square roots and divisions: one flat pass over the entries (no branch
    on the outcome) lists the touching ones in ``plist``, clears the history of those that
    stopped touching and adds the wells; then blocks of ``LAW_BLOCK`` contacts are gathered
    into contiguous columns, go through :func:`_law` (vectorised, several contacts at once)
    grouped by pair of species, and are added to the forces in list order."""
    ncontact = 0
    # unsigned indices: numba emits no negative-index wrap-around for them
    ur0 = np.uint64(r0)
    ujhi = np.uint64(jhi)
    nout = 0
    record = rec.shape[0] == nbr.shape[0] and nbr.shape[0] > 0
    nq = params.shape[0]
    anywell = False
    anyhertz = False
    uniform = True
    special = False  # lever arms at the contact point, rolling resistance or bonds
    for q in range(nq):
        if params[q, KA] > 0.0:
            anywell = True
            if use_bonds:
                special = True
        if (params[q, ARM] != 0.0 or params[q, KR] > 0.0 or params[q, GR] > 0.0
                or params[q, TWIST] != 0.0):
            special = True
        for c in range(KN, MU + 1):
            if params[q, c] != params[0, c]:
                uniform = False
        if params[q, HERTZ] != 0.0:
            anyhertz = True
    p0 = start[r0]
    p1 = start[r1]
    k = p0
    if not anywell:
        # a pair that stops touching forgets its history: its flag goes (by a product: a
        # select here compiles to a branch on the outcome, which mispredicts); its row is
        # stale until it touches again, and read only under the flag
        for p in range(np.uint64(p0), np.uint64(p1)):
            i = np.uint64(rows[p])
            j = np.uint64(nbr[p])
            kk = np.uint64(code[p])
            delx = pos[i, 0] - (pos[j, 0] + t[kk, 0])
            dely = pos[i, 1] - (pos[j, 1] + t[kk, 1])
            delz = pos[i, 2] - (pos[j, 2] + t[kk, 2])
            rsq = delx * delx + dely * dely + delz * delz
            radsum = radius[i] + radius[j]
            apart = rsq >= radsum * radsum
            plist[k] = p
            k += 1 - apart
            touch[p] = touch[p] * (1 - apart)
        if record:
            for p in range(p0, p1):
                rec[p, 0] = 0.0
                rec[p, 1] = 0.0
                rec[p, 2] = 0.0
    # with wells: every entry, the well's force and the bond of those apart
    for p in range(p0, p1 if anywell else p0):
        i = np.uint64(rows[p])
        j = np.uint64(nbr[p])
        kk = np.uint64(code[p])
        delx = pos[i, 0] - (pos[j, 0] + t[kk, 0])
        dely = pos[i, 1] - (pos[j, 1] + t[kk, 1])
        delz = pos[i, 2] - (pos[j, 2] + t[kk, 2])
        rsq = delx * delx + dely * dely + delz * delz
        radsum = radius[i] + radius[j]
        apart = rsq >= radsum * radsum
        plist[k] = p
        k += 1 - apart
        if record:
            rec[p, 0] = 0.0
            rec[p, 1] = 0.0
            rec[p, 2] = 0.0
        if apart:
            bonded = touch[p] & BONDED
            touch[p] = 0
            for c in range(NHIST):
                hist[p, c] = 0.0
            q = species[i] * nspecies + species[j]
            ka = params[q, KA]
            if ka > 0.0:
                rc = params[q, RC]
                lim = rc * radsum
                inwell = rsq < lim * lim
                if use_bonds:
                    if not inwell:
                        bonded = 0
                    elif bonded != 0 and update and p_break > 0.0:
                        a = ids[i]
                        b = ids[j]
                        if pair_uniform(seed, step, min(a, b), max(a, b)) < p_break:
                            bonded = 0
                    touch[p] = bonded
                    inwell = inwell and bonded != 0
                if inwell:
                    # the coated pairs' well, the engine's pair formula
                    r = np.sqrt(rsq)
                    _, du, _ = pair_terms(r, radsum, params[q, KN], ka, rc, False)
                    fw = -du / r
                    f[i, 0] += fw * delx
                    f[i, 1] += fw * dely
                    f[i, 2] += fw * delz
                    if j >= ur0 and j < ujhi:
                        f[j, 0] -= fw * delx
                        f[j, 1] -= fw * dely
                        f[j, 2] -= fw * delz
                    else:
                        nout = _out_row(j, seen, outl, nout)
                        fb[j, 0] -= fw * delx
                        fb[j, 1] -= fw * dely
                        fb[j, 2] -= fw * delz
                    if record:
                        rec[p, 0] = fw * delx
                        rec[p, 1] = fw * dely
                        rec[p, 2] = fw * delz
    buf = np.empty((NLAW, LAW_BLOCK))
    slot = np.empty(LAW_BLOCK, np.int64)
    qof = np.empty(LAW_BLOCK, np.int64)
    qstart = np.zeros(nq + 1, np.int64)
    for b0 in range(p0, k, LAW_BLOCK):
        nb = min(LAW_BLOCK, k - b0)
        # the block's slots, grouped by pair of species (stable: list order within a group)
        if uniform:
            for u in range(nb):
                slot[u] = u
            qstart[0] = 0
            for q in range(1, nq + 1):
                qstart[q] = nb
        else:
            for q in range(nq + 1):
                qstart[q] = 0
            for u in range(nb):
                p = np.uint64(plist[b0 + u])
                q = species[rows[p]] * nspecies + species[nbr[p]]
                qof[u] = q
                qstart[q + 1] += 1
            for q in range(nq):
                qstart[q + 1] += qstart[q]
            for u in range(nb):
                q = qof[u]
                slot[u] = qstart[q]
                qstart[q] += 1
            for q in range(nq, 0, -1):
                qstart[q] = qstart[q - 1]
            qstart[0] = 0
        for u in range(nb):
            p = np.uint64(plist[b0 + u])
            s = slot[u]
            i = np.uint64(rows[p])
            j = np.uint64(nbr[p])
            kk = np.uint64(code[p])
            radi = radius[i]
            radj = radius[j]
            buf[0, s] = pos[i, 0] - (pos[j, 0] + t[kk, 0])
            buf[1, s] = pos[i, 1] - (pos[j, 1] + t[kk, 1])
            buf[2, s] = pos[i, 2] - (pos[j, 2] + t[kk, 2])
            buf[3, s] = vel[i, 0] - vel[j, 0]
            buf[4, s] = vel[i, 1] - vel[j, 1]
            buf[5, s] = vel[i, 2] - vel[j, 2]
            buf[6, s] = radi * omega[i, 0] + radj * omega[j, 0]
            buf[7, s] = radi * omega[i, 1] + radj * omega[j, 1]
            buf[8, s] = radi * omega[i, 2] + radj * omega[j, 2]
            buf[9, s] = radi + radj
            buf[10, s] = mass[i]
            buf[11, s] = mass[j]
            keep = (touch[p] & TOUCHING) != 0
            buf[12, s] = hist[p, 0] if keep else 0.0
            buf[13, s] = hist[p, 1] if keep else 0.0
            buf[14, s] = hist[p, 2] if keep else 0.0
        for q in range(nq):
            a = qstart[q]
            b = qstart[q + 1] if not uniform else nb
            if b > a:
                _law(b - a, buf[0, a:b], buf[1, a:b], buf[2, a:b], buf[3, a:b], buf[4, a:b],
                     buf[5, a:b], buf[6, a:b], buf[7, a:b], buf[8, a:b], buf[9, a:b],
                     buf[10, a:b], buf[11, a:b], buf[12, a:b], buf[13, a:b], buf[14, a:b],
                     params[q, KN], params[q, KT], params[q, GN], params[q, GT],
                     params[q, MU], dt, update, params[q, TANG] != 0.0)
            if uniform:
                break
        for u in range(nb):
            p = np.uint64(plist[b0 + u])
            s = slot[u]
            i = np.uint64(rows[p])
            j = np.uint64(nbr[p])
            ncontact += 1
            fresh = (touch[p] & TOUCHING) == 0
            touch[p] = TOUCHING
            hist[p, 0] = buf[12, s]
            hist[p, 1] = buf[13, s]
            hist[p, 2] = buf[14, s]
            if anyhertz and params[species[i] * nspecies + species[j], HERTZ] != 0.0:
                # Hertz: the law's force, torque and Coulomb bound times the contact radius
                # (the history does not change: the slip compares and rescales both sides)
                radi = radius[i]
                radj = radius[j]
                radsum = radi + radj
                polyhertz = np.sqrt((radsum - buf[6, s]) * radi * radj / radsum)
                for c in (0, 1, 2, 3, 4, 5, 7):
                    buf[c, s] *= polyhertz
            fx = buf[0, s]
            fy = buf[1, s]
            fz = buf[2, s]
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            if j >= ur0 and j < ujhi:
                f[j, 0] -= fx
                f[j, 1] -= fy
                f[j, 2] -= fz
            else:
                nout = _out_row(j, seen, outl, nout)
                fb[j, 0] -= fx
                fb[j, 1] -= fy
                fb[j, 2] -= fz
            if record:
                rec[p, 0] = fx
                rec[p, 1] = fy
                rec[p, 2] = fz
            tor1 = buf[3, s]
            tor2 = buf[4, s]
            tor3 = buf[5, s]
            radi = radius[i]
            radj = radius[j]
            armi = radi
            armj = radj
            q = 0
            if special:
                q = species[i] * nspecies + species[j]
                if use_bonds and params[q, KA] > 0.0:
                    touch[p] = TOUCHING | BONDED
                if params[q, ARM] != 0.0:
                    half = 0.5 * (radi + radj - buf[6, s])
                    armi = radi - half
                    armj = radj - half
            tq[i, 0] -= armi * tor1
            tq[i, 1] -= armi * tor2
            tq[i, 2] -= armi * tor3
            if j >= ur0 and j < ujhi:
                tq[j, 0] -= armj * tor1
                tq[j, 1] -= armj * tor2
                tq[j, 2] -= armj * tor3
            else:
                tb[j, 0] -= armj * tor1
                tb[j, 1] -= armj * tor2
                tb[j, 2] -= armj * tor3
            kr = params[q, KR]
            gr = params[q, GR]
            tw = params[q, TWIST]
            rolls = special and (kr > 0.0 or gr > 0.0)
            twists = special and tw != 0.0
            if rolls or twists:
                r = buf[6, s]
                if fresh:
                    for c in range(3, NHIST):
                        hist[p, c] = 0.0
                kk = np.uint64(code[p])
                rinv = 1.0 / r
                n1 = (pos[i, 0] - (pos[j, 0] + t[kk, 0])) * rinv
                n2 = (pos[i, 1] - (pos[j, 1] + t[kk, 1])) * rinv
                n3 = (pos[i, 2] - (pos[j, 2] + t[kk, 2])) * rinv
                reff = radi * radj / (radi + radj)
                w1 = omega[i, 0] - omega[j, 0]
                w2 = omega[i, 1] - omega[j, 1]
                w3 = omega[i, 2] - omega[j, 2]
                t1 = 0.0
                t2 = 0.0
                t3 = 0.0
                if rolls:
                    t1, t2, t3 = _rolling(hist, p, n1, n2, n3, reff, w1, w2, w3, kr, gr,
                                          params[q, MUR] * abs(buf[7, s]), dt, update)
                if twists:
                    mi = mass[i]
                    mj = mass[j]
                    ktw, gtw, mutw = _twist_coefficients(
                        params, q, radi + radj - r, reff, mi * mj / (mi + mj))
                    mt = _twisting(hist, p, w1 * n1 + w2 * n2 + w3 * n3, ktw, gtw,
                                   mutw * abs(buf[7, s]), dt, update)
                    t1 += mt * n1
                    t2 += mt * n2
                    t3 += mt * n3
                tq[i, 0] += t1
                tq[i, 1] += t2
                tq[i, 2] += t3
                if j >= ur0 and j < ujhi:
                    tq[j, 0] -= t1
                    tq[j, 1] -= t2
                    tq[j, 2] -= t3
                else:
                    tb[j, 0] -= t1
                    tb[j, 1] -= t2
                    tb[j, 2] -= t3
    return ncontact, nout


@njit(**NJIT_NP)
def _out_row(j, seen, outl, nout):
    """List grain ``j`` in a chunk's buffered rows ``outl`` (``nout`` so far) unless
    ``seen``; returns the new count."""
    if seen[j] == 0:
        seen[j] = 1
        outl[nout] = j
        nout += 1
    return nout


@njit(**NJIT_NP)
def _law(nb, X, Y, Z, V1, V2, V3, W1, W2, W3, RS, MI, MJ, S1, S2, S3, kn, kt, gamman, gammat,
         xmu, dt, update, rotate):
    """The contact law (module doc, LAMMPS's order of operations) of ``nb`` contacts of one
    pair of species, in place: in, del = r_i - r_j (X, Y, Z), v_i - v_j (V), R_i w_i + R_j
    w_j (W), R_i + R_j (RS), the masses (MI, MJ) and the tangential history (S); out, the
    force on i (X, Y, Z), the torque's n x F_t / r part (V; the callers multiply by the
    lever arms), r (W1), the normal force along del's unit length times r (W2: the Coulomb
    bound over mu) and the new history (S). ``rotate``: the history's frame as LAMMPS ``pair
    granular ... tangential linear_history`` (turned into the tangent plane at constant length,
    then advanced) instead of gran/hooke/history's (advanced, then projected). No branch on a
    contact's outcome (the slip is a select), so that LLVM vectorises the loop."""
    for u in range(nb):
        delx = X[u]
        dely = Y[u]
        delz = Z[u]
        rsq = delx * delx + dely * dely + delz * delz
        r = np.sqrt(rsq)
        rinv = 1.0 / r
        rsqinv = 1.0 / rsq
        vr1 = V1[u]
        vr2 = V2[u]
        vr3 = V3[u]
        vnnr = vr1 * delx + vr2 * dely + vr3 * delz
        vt1 = vr1 - delx * vnnr * rsqinv
        vt2 = vr2 - dely * vnnr * rsqinv
        vt3 = vr3 - delz * vnnr * rsqinv
        wr1 = W1[u] * rinv
        wr2 = W2[u] * rinv
        wr3 = W3[u] * rinv
        mi = MI[u]
        mj = MJ[u]
        meff = mi * mj / (mi + mj)
        damp = meff * gamman * vnnr * rsqinv
        ccel = kn * (RS[u] - r) * rinv - damp
        vtr1 = vt1 - (delz * wr2 - dely * wr3)
        vtr2 = vt2 - (delx * wr3 - delz * wr1)
        vtr3 = vt3 - (dely * wr1 - delx * wr2)
        s1 = S1[u]
        s2 = S2[u]
        s3 = S3[u]
        if rotate:
            # pair granular's linear_history: the history is first turned into the new
            # tangent plane at constant length (where its normal part matters), then grows
            if update:
                rsht = (s1 * delx + s2 * dely + s3 * delz) * rinv
                frame = abs(rsht) * kt > EPSILON * (xmu * abs(ccel * r))
                hmag = np.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
                p1 = s1 - rsht * delx * rinv
                p2 = s2 - rsht * dely * rinv
                p3 = s3 - rsht * delz * rinv
                prjmag = np.sqrt(p1 * p1 + p2 * p2 + p3 * p3)
                sp = hmag / prjmag if prjmag > 0.0 else 0.0
                s1 = p1 * sp if frame else s1
                s2 = p2 * sp if frame else s2
                s3 = p3 * sp if frame else s3
                s1 += dt * vtr1
                s2 += dt * vtr2
                s3 += dt * vtr3
            shrmag = np.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
        else:
            if update:
                s1 += vtr1 * dt
                s2 += vtr2 * dt
                s3 += vtr3 * dt
            shrmag = np.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
            if update:
                rsht = (s1 * delx + s2 * dely + s3 * delz) * rsqinv
                s1 -= rsht * delx
                s2 -= rsht * dely
                s3 -= rsht * delz
        dt1 = meff * gammat * vtr1
        dt2 = meff * gammat * vtr2
        dt3 = meff * gammat * vtr3
        fs1 = -(kt * s1 + dt1)
        fs2 = -(kt * s2 + dt2)
        fs3 = -(kt * s3 + dt3)
        fs = np.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
        fnr = ccel * r
        fn = xmu * abs(fnr)
        # on slip the history is rescaled so that the force is the capped one; without a
        # history or a spring the tangential force is 0 (LAMMPS)
        slip = fs > fn
        rescale = slip & (shrmag != 0.0) & (kt > 0.0)
        c = fn / fs
        sc = c if rescale else (0.0 if slip else 1.0)
        q1 = c * (s1 + dt1 / kt) - dt1 / kt
        q2 = c * (s2 + dt2 / kt) - dt2 / kt
        q3 = c * (s3 + dt3 / kt) - dt3 / kt
        s1 = q1 if rescale else s1
        s2 = q2 if rescale else s2
        s3 = q3 if rescale else s3
        fs1 *= sc
        fs2 *= sc
        fs3 *= sc
        S1[u] = s1
        S2[u] = s2
        S3[u] = s3
        X[u] = delx * ccel + fs1
        Y[u] = dely * ccel + fs2
        Z[u] = delz * ccel + fs3
        V1[u] = rinv * (dely * fs3 - delz * fs2)
        V2[u] = rinv * (delz * fs1 - delx * fs3)
        V3[u] = rinv * (delx * fs2 - dely * fs1)
        W1[u] = r
        W2[u] = fnr


@njit(**NJIT_NP)
def _slider(h1, h2, h3, v1, v2, v3, k, kslip, kcheck, g, crit, hmag):
    """Spring-dashpot-slider of a history h (LAMMPS's wall tangential and rolling terms):
    F = -k h - g v; above ``crit`` F is scaled to it and h becomes the elastic part of the
    capped force over ``kslip``, or F is zero where there is no history to rescale (``hmag``
    0, or no spring: ``kcheck`` 0). Returns (F, h)."""
    f1 = -k * h1 - g * v1
    f2 = -k * h2 - g * v2
    f3 = -k * h3 - g * v3
    magf = np.sqrt(f1 * f1 + f2 * f2 + f3 * f3)
    if magf > crit:
        if hmag != 0.0 and kcheck > 0.0:
            c = crit / magf
            f1 *= c
            f2 *= c
            f3 *= c
            h1 = -(f1 + g * v1) / kslip
            h2 = -(f2 + g * v2) / kslip
            h3 = -(f3 + g * v3) / kslip
        else:
            f1 = 0.0
            f2 = 0.0
            f3 = 0.0
    return f1, f2, f3, h1, h2, h3


@njit(**NJIT_NP)
def _turn_into_plane(h1, h2, h3, n1, n2, n3, k, crit):
    """A history vector h turned into the plane normal to the unit n at constant length,
    where its normal part matters (|h . n| k > EPSILON crit, LAMMPS gran_sub_mod's rule for
    the rolling history and linear_history's frame); h as it is otherwise."""
    hn = h1 * n1 + h2 * n2 + h3 * n3
    if abs(hn) * k > EPSILON * crit:
        hmag = np.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
        h1 -= hn * n1
        h2 -= hn * n2
        h3 -= hn * n3
        prjmag = np.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
        sc = hmag / prjmag if prjmag > 0.0 else 0.0
        h1 *= sc
        h2 *= sc
        h3 *= sc
    return h1, h2, h3


@njit(**NJIT_NP)
def _rolling(hist, p, n1, n2, n3, reff, w1, w2, w3, kr, gr, frcrit, dt, update):
    """Rolling resistance of one contact (LAMMPS ``pair granular ... rolling sds``): the
    rolling velocity v_r = R_eff (w_i - w_j) x n accumulates in the history columns 3..5
    (re-projected into the tangent plane at constant length), F_r = -k_r xi_r - gamma_r v_r
    capped at mu_r |F_n| (xi_r rescaled on slip); returns the torque R_eff n x F_r on i (-it
    on j)."""
    vr1 = reff * (w2 * n3 - w3 * n2)
    vr2 = reff * (w3 * n1 - w1 * n3)
    vr3 = reff * (w1 * n2 - w2 * n1)
    h1 = hist[p, 3]
    h2 = hist[p, 4]
    h3 = hist[p, 5]
    if update:
        h1, h2, h3 = _turn_into_plane(h1, h2, h3, n1, n2, n3, kr, frcrit)
        h1 += dt * vr1
        h2 += dt * vr2
        h3 += dt * vr3
    fr1, fr2, fr3, h1, h2, h3 = _slider(h1, h2, h3, vr1, vr2, vr3, kr, kr, kr, gr, frcrit,
                                        np.sqrt(h1 * h1 + h2 * h2 + h3 * h3))
    hist[p, 3] = h1
    hist[p, 4] = h2
    hist[p, 5] = h3
    return (reff * (n2 * fr3 - n3 * fr2), reff * (n3 * fr1 - n1 * fr3),
            reff * (n1 * fr2 - n2 * fr1))


@njit(**NJIT_NP)
def _twist_coefficients(params, q, delta, reff, meff):
    """(k, gamma, mu) of the twisting torque of a contact of row ``q``: the sds
    coefficients, or Marshall's (LAMMPS ``twisting marshall``, Marshall, J. Comput. Phys.
    228, 1541 (2009), eq. 32) from the tangential law and the contact radius a = sqrt(delta
    R_eff): k = k_t a^2 / 2, gamma = m_eff gamma_t a^2 / 2 (times a with the Hertz normal,
    whose tangential dashpot is), mu = 2/3 mu a."""
    if params[q, TWIST] == 1.0:
        return params[q, KTW], params[q, GTW], params[q, MUTW]
    a = np.sqrt(delta * reff)
    damp = meff * params[q, GT]
    if params[q, HERTZ] != 0.0:
        damp *= a
    return 0.5 * params[q, KT] * a * a, 0.5 * damp * a * a, 2.0 / 3.0 * params[q, MU] * a


@njit(**NJIT_NP)
def _twisting(hist, p, magtwist, k, gamma, mtcrit, dt, update):
    """Twisting resistance of one contact (LAMMPS ``pair granular ... twisting``): the twist
    rate (w_i - w_j) . n accumulates in history column 6, M = -k theta - gamma (w_i - w_j) .
    n capped at ``mtcrit`` = mu_twist |F_n| (on slip theta becomes the elastic part of the
    capped torque; the cap's sign is the twist rate's, as LAMMPS). Returns M: the torque M n
    on i (-M n on j)."""
    h = hist[p, 6]
    if update:
        h += magtwist * dt
    m = -k * h - gamma * magtwist
    sign = (1.0 if magtwist > 0.0 else 0.0) - (1.0 if magtwist < 0.0 else 0.0)
    if abs(m) > mtcrit:
        # without a spring the angle is idle (LAMMPS divides by k = 0)
        h = (mtcrit * sign - gamma * magtwist) / k if k > 0.0 else 0.0
        m = -mtcrit * sign
    hist[p, 6] = h
    return m


@njit(**NJIT)
def wall_forces(pos, vel, omega, radius, mass, species, walls, wparams, whist, wtouch, dt,
                update, f, tq, rec):
    """Add the forces and torques of the planes ``walls`` (W, NWALL: a point, the unit normal
    towards the grains, the velocity, the angular velocity, a point of the rotation axis) to
    ``f``, ``tq``, with LAMMPS ``fix wall/gran hooke/history`` semantics (a plane of radius
    0, m_eff = m_i, contact while the distance d = (x - p) . n to the plane is below R in
    magnitude, both sides as LAMMPS's ``zplane``); the wall's velocity at the contact, the
    foot x - d n of the grain's centre, is v + Omega x (x - d n - c) (LAMMPS's planes do not
    rotate), and the rolling and twisting rates are those of w_i - Omega. ``wparams`` (S,
    NPARAM) per species, ``whist`` (N W, NHIST) and ``wtouch`` (N W,) the history of each
    grain's contact with each wall (row i W + w); ``rec`` (N, 3) or (0, 3): where given,
    each grain's total wall force. Returns the contacts."""
    n = pos.shape[0]
    nw = walls.shape[0]
    ncontact = 0
    record = rec.shape[0] == n and n > 0
    for i in range(n):
        if record:
            rec[i, 0] = 0.0
            rec[i, 1] = 0.0
            rec[i, 2] = 0.0
        radi = radius[i]
        for w in range(nw):
            p = i * nw + w
            d = ((pos[i, 0] - walls[w, 0]) * walls[w, 3] + (pos[i, 1] - walls[w, 1]) * walls[w, 4]
                 + (pos[i, 2] - walls[w, 2]) * walls[w, 5])
            rsq = d * d
            if not rsq < radi * radi:
                if wtouch[p] != 0:
                    wtouch[p] = 0
                    for c in range(NHIST):
                        whist[p, c] = 0.0
                continue
            ncontact += 1
            si = species[i]
            kn = wparams[si, KN]
            kt = wparams[si, KT]
            gamman = wparams[si, GN]
            gammat = wparams[si, GT]
            xmu = wparams[si, MU]
            r = np.sqrt(rsq)
            rinv = 1.0 / r
            delta = radi - r
            # n: the unit vector from the plane to the grain
            n1 = d * walls[w, 3] * rinv
            n2 = d * walls[w, 4] * rinv
            n3 = d * walls[w, 5] * rinv
            ox = walls[w, 9]
            oy = walls[w, 10]
            oz = walls[w, 11]
            spinning = ox != 0.0 or oy != 0.0 or oz != 0.0
            vw1 = walls[w, 6]
            vw2 = walls[w, 7]
            vw3 = walls[w, 8]
            if spinning:
                # the plate's surface velocity at the foot of the grain's centre
                c1 = pos[i, 0] - d * walls[w, 3] - walls[w, 12]
                c2 = pos[i, 1] - d * walls[w, 4] - walls[w, 13]
                c3 = pos[i, 2] - d * walls[w, 5] - walls[w, 14]
                vw1 += oy * c3 - oz * c2
                vw2 += oz * c1 - ox * c3
                vw3 += ox * c2 - oy * c1
            vr1 = vel[i, 0] - vw1
            vr2 = vel[i, 1] - vw2
            vr3 = vel[i, 2] - vw3
            vnnr = vr1 * n1 + vr2 * n2 + vr3 * n3
            vt1 = vr1 - vnnr * n1
            vt2 = vr2 - vnnr * n2
            vt3 = vr3 - vnnr * n3
            wr1 = radi * omega[i, 0]
            wr2 = radi * omega[i, 1]
            wr3 = radi * omega[i, 2]
            vtr1 = vt1 - (wr2 * n3 - wr3 * n2)
            vtr2 = vt2 - (wr3 * n1 - wr1 * n3)
            vtr3 = vt3 - (wr1 * n2 - wr2 * n1)
            meff = mass[i]
            fntot = kn * delta - meff * gamman * vnnr
            damp = meff * gammat
            hertz = wparams[si, HERTZ] != 0.0
            wallkt = wparams[si, WALL_KT] != 0.0
            # the contact radius a = sqrt(delta R): Hertz scales the normal force, the
            # tangential spring and both dashpots by it (LAMMPS fix wall/gran hertz/history)
            a = np.sqrt(delta * radi) if (hertz or wallkt) else 1.0
            if hertz:
                fntot *= a
                damp *= a
            fscrit = abs(fntot) * xmu
            wtouch[p] = TOUCHING
            s1 = whist[p, 0]
            s2 = whist[p, 1]
            s3 = whist[p, 2]
            ks = kt
            if hertz or wallkt:
                ks = kt * a
            if wparams[si, TANG] != 0.0:
                # linear_history's frame (see _law)
                if update:
                    s1, s2, s3 = _turn_into_plane(s1, s2, s3, n1, n2, n3, ks, fscrit)
                    s1 += dt * vtr1
                    s2 += dt * vtr2
                    s3 += dt * vtr3
                shrmag = np.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
            else:
                if update:
                    s1 += dt * vtr1
                    s2 += dt * vtr2
                    s3 += dt * vtr3
                shrmag = np.sqrt(s1 * s1 + s2 * s2 + s3 * s3)
                if update:
                    rsht = s1 * n1 + s2 * n2 + s3 * n3
                    s1 -= rsht * n1
                    s2 -= rsht * n2
                    s3 -= rsht * n3
            # the history of the capped force: over the spring's k_t a (as a pair's), or
            # over k_t unscaled (LAMMPS's walls)
            kslip = kt if wallkt else ks
            fs1, fs2, fs3, s1, s2, s3 = _slider(s1, s2, s3, vtr1, vtr2, vtr3, ks, kslip, kt,
                                                damp, fscrit, shrmag)
            whist[p, 0] = s1
            whist[p, 1] = s2
            whist[p, 2] = s3
            fx = fntot * n1 + fs1
            fy = fntot * n2 + fs2
            fz = fntot * n3 + fs3
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            if record:
                rec[i, 0] += fx
                rec[i, 1] += fy
                rec[i, 2] += fz
            # tau = -R (n x F_t)
            tq[i, 0] -= radi * (n2 * fs3 - n3 * fs2)
            tq[i, 1] -= radi * (n3 * fs1 - n1 * fs3)
            tq[i, 2] -= radi * (n1 * fs2 - n2 * fs1)
            kr = wparams[si, KR]
            gr = wparams[si, GR]
            w1 = omega[i, 0] - ox
            w2 = omega[i, 1] - oy
            w3 = omega[i, 2] - oz
            if kr > 0.0 or gr > 0.0:
                t1, t2, t3 = _rolling(whist, p, n1, n2, n3, radi, w1, w2, w3, kr, gr,
                                      wparams[si, MUR] * abs(fntot), dt, update)
                tq[i, 0] += t1
                tq[i, 1] += t2
                tq[i, 2] += t3
            if wparams[si, TWIST] != 0.0:
                ktw, gtw, mutw = _twist_coefficients(wparams, si, delta, radi, meff)
                mt = _twisting(whist, p, w1 * n1 + w2 * n2 + w3 * n3, ktw, gtw,
                               mutw * abs(fntot), dt, update)
                tq[i, 0] += mt * n1
                tq[i, 1] += mt * n2
                tq[i, 2] += mt * n3
    return ncontact


@njit(**NJIT_PAR)
def parallel_wall_forces(pos, vel, omega, radius, mass, species, walls, wparams, whist, wtouch,
                         dt, update, f, tq, rec):
    """:func:`wall_forces` in parallel over fixed blocks of grains (a grain's wall terms are
    its own: the result does not depend on the thread count)."""
    n = pos.shape[0]
    nw = walls.shape[0]
    record = rec.shape[0] == n and n > 0
    nblk = 16
    counts = np.zeros(nblk, np.int64)
    for c in prange(nblk):
        i0 = c * n // nblk
        i1 = (c + 1) * n // nblk
        rc = rec[i0:i1] if record else rec[0:0]
        counts[c] = wall_forces(pos[i0:i1], vel[i0:i1], omega[i0:i1], radius[i0:i1],
                                mass[i0:i1], species[i0:i1], walls, wparams,
                                whist[i0 * nw:i1 * nw], wtouch[i0 * nw:i1 * nw], dt, update,
                                f[i0:i1], tq[i0:i1], rc)
    return np.sum(counts)


@njit(**NJIT)
def move_walls(walls, dt):
    """Advance the walls (W, NWALL) by one step ``dt``: the point and the axis point move by
    v dt; a wall with an angular velocity Omega then turns its normal and its point about
    the axis through the axis point by the angle |Omega| dt (Rodrigues' formula)."""
    for w in range(walls.shape[0]):
        for a in range(3):
            walls[w, a] += dt * walls[w, 6 + a]
            walls[w, 12 + a] += dt * walls[w, 6 + a]
        ox = walls[w, 9]
        oy = walls[w, 10]
        oz = walls[w, 11]
        rate = np.sqrt(ox * ox + oy * oy + oz * oz)
        if rate == 0.0:
            continue
        k1 = ox / rate
        k2 = oy / rate
        k3 = oz / rate
        cs = np.cos(rate * dt)
        sn = np.sin(rate * dt)
        for a in range(3):
            walls[w, a] -= walls[w, 12 + a]
        for base in (0, 3):  # the point relative to the axis point, the normal
            u1 = walls[w, base]
            u2 = walls[w, base + 1]
            u3 = walls[w, base + 2]
            kd = (k1 * u1 + k2 * u2 + k3 * u3) * (1.0 - cs)
            walls[w, base] = u1 * cs + (k2 * u3 - k3 * u2) * sn + k1 * kd
            walls[w, base + 1] = u2 * cs + (k3 * u1 - k1 * u3) * sn + k2 * kd
            walls[w, base + 2] = u3 * cs + (k1 * u2 - k2 * u1) * sn + k3 * kd
        for a in range(3):
            walls[w, a] += walls[w, 12 + a]


@njit(**NJIT)
def transfer_history(start, nbr, hist, touch, inv, start2, nbr2):
    """History (M2, NHIST) and touch flags (M2,) of the list (``start2``, ``nbr2``) from those
    of (``start``, ``nbr``), whose grain i is grain ``inv[i]`` of the new list (the grains
    are renumbered at a build), by matching the pair {i, j}: a pair listed in both keeps its
    history and bond, a new pair starts from zero (a bonded pair is within r_c s, inside every
    list). A pair listed the other way round, (j, i), gets its tangential history negated
    (it is odd in (i, j), as v_i - v_j and n are; the rolling history, from (w_i - w_j) x n,
    is even)."""
    n = start2.shape[0] - 1
    m2 = nbr2.shape[0]
    hist2 = np.zeros((m2, NHIST))
    touch2 = np.zeros(m2, np.int8)
    # the old entries with a history (about one per contact), bucketed by their lower grain's
    # new index; src is the entry, negative (-1 - q) where its first grain is the higher
    cnt = np.zeros(n + 1, np.int64)
    for i in range(n):
        for q in range(start[i], start[i + 1]):
            if touch[q] != 0:
                cnt[min(inv[i], inv[nbr[q]]) + 1] += 1
    for i in range(n):
        cnt[i + 1] += cnt[i]
    other = np.empty(cnt[n], np.int64)
    src = np.empty(cnt[n], np.int64)
    fill = cnt[:n].copy()
    for i in range(n):
        for q in range(start[i], start[i + 1]):
            if touch[q] != 0:
                a = inv[i]
                b = inv[nbr[q]]
                lo = min(a, b)
                e = fill[lo]
                fill[lo] += 1
                other[e] = max(a, b)
                src[e] = q if a < b else -1 - q
    for i in range(n):
        for p in range(start2[i], start2[i + 1]):
            j = nbr2[p]
            lo = min(i, j)
            hi = max(i, j)
            for e in range(cnt[lo], cnt[lo + 1]):
                if other[e] == hi:
                    q = src[e]
                    flip = (q < 0) != (i > j)
                    if q < 0:
                        q = -1 - q
                    touch2[p] = touch[q]
                    for c in range(NHIST):
                        hist2[p, c] = hist[q, c]
                    if flip:
                        for c in range(3):
                            hist2[p, c] = -hist2[p, c]
                    break
    return hist2, touch2


@njit(**NJIT)
def contact_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
                   start, nbr, code, t, hist, touch, whist, wtouch, dt, update, f, tq, rec,
                   wrec, use_bonds, p_break, seed, step, fbuf, tbuf, seen, outl, rows, plist,
                   ids):
    """Add the walls' and the pair contacts' forces and torques to ``f``, ``tq``. The pairs go
    through :func:`chunked_pair_forces` with the buffers ``fbuf``, ``tbuf`` (C, N, 3), all
    zero, ``seen`` (C, N) int8 zero and ``outl`` (C, N) int32 where C > 1; ``rows``,
    ``plist``, ``ids``: see :func:`pair_forces`. Returns (pair, wall) contact counts."""
    n = pos.shape[0]
    nwall = 0
    if walls.shape[0] > 0:
        nwall = parallel_wall_forces(pos, vel, omega, radius, mass, species, walls, wparams,
                                     whist, wtouch, dt, update, f, tq, wrec)
    if fbuf.shape[0] > 1:
        npair = chunked_pair_forces(pos, vel, omega, radius, mass, species, nspecies, params,
                                    start, nbr, code, t, hist, touch, dt, update, f, tq, rec,
                                    use_bonds, p_break, seed, step, fbuf, tbuf, seen, outl,
                                    rows, plist, ids)
    else:
        npair, _ = pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start,
                               nbr, code, t, hist, touch, dt, update, f, tq, rec, use_bonds,
                               p_break, seed, step, 0, n, n, f, tq, rows, plist,
                               seen[0], outl[0], ids)
    return npair, nwall


@njit(**NJIT)
def all_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
               gravity, start, nbr, code, t, hist, touch, whist, wtouch, dt, update, f,
               tq, rec, wrec, use_bonds, p_break, seed, step, drag, fbuf, tbuf, seen, outl,
               rows, plist, ids):
    """``f`` = m g - m drag v, ``tq`` = 0, then the walls and the pair contacts added
    (:func:`contact_forces`; one pass over the grains before the pairs; LAMMPS adds pair,
    gravity, wall: the same terms, summed in another order). Returns (pair, wall) contact
    counts."""
    n = pos.shape[0]
    for i in range(n):
        for a in range(3):
            f[i, a] = mass[i] * gravity[a]
            tq[i, a] = 0.0
        if drag > 0.0:
            for a in range(3):
                f[i, a] -= mass[i] * drag * vel[i, a]
    return contact_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams,
                          walls, start, nbr, code, t, hist, touch, whist, wtouch, dt, update,
                          f, tq, rec, wrec, use_bonds, p_break, seed, step, fbuf, tbuf, seen,
                          outl, rows, plist, ids)


@njit(**NJIT_PAR)
def chunked_pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start, nbr,
                        code, t, hist, touch, dt, update, f, tq, rec, use_bonds, p_break, seed,
                        step, fbuf, tbuf, seen, outl, rows, plist, ids):
    """:func:`pair_forces` over C = ``fbuf.shape[0]`` chunks of rows with about equal numbers
    of entries, run in parallel: chunk c adds into the rows of ``f``, ``tq`` it owns (its own
    rows) and into its buffers ``fbuf[c]``, ``tbuf[c]`` (N, 3, zero on entry) where the second
    grain of a pair is another chunk's (a layer of grains next to the chunk, and, in a list in
    cell order, the grains across the periodic faces). Those rows, listed in ``outl[c]`` in
    the order the chunk first wrote them, are then added to ``f``, ``tq`` in chunk order and
    zeroed. C is fixed by the machine and N (``_config.force_chunks``), never by the thread
    count, so the result is bitwise the same for any number of threads. Each entry's
    history belongs to its row's chunk."""
    nc = fbuf.shape[0]
    bounds = chunk_bounds(start, nc)
    counts = np.zeros(nc, np.int64)
    nout = np.zeros(nc, np.int64)
    for c in prange(nc):
        counts[c], nout[c] = pair_forces(pos, vel, omega, radius, mass, species, nspecies,
                                         params, start, nbr, code, t, hist, touch, dt, update,
                                         f, tq, rec, use_bonds, p_break, seed, step, bounds[c],
                                         bounds[c + 1], bounds[c + 1], fbuf[c], tbuf[c], rows,
                                         plist, seen[c], outl[c], ids)
    total = 0
    for c in range(nc):
        total += counts[c]
        for k in range(nout[c]):
            i = outl[c, k]
            seen[c, i] = 0
            for a in range(3):
                f[i, a] += fbuf[c, i, a]
                tq[i, a] += tbuf[c, i, a]
                fbuf[c, i, a] = 0.0
                tbuf[c, i, a] = 0.0
    return total


@njit(**NJIT)
def z_range_ok(pos, zlo, zhi):
    """Whether every grain's z lies in [zlo, zhi]."""
    for i in range(pos.shape[0]):
        z = pos[i, 2]
        if not (z >= zlo and z <= zhi):
            return False
    return True


@njit(**NJIT)
def _permute(a, order):
    """The rows of ``a`` in the new order, in place: row q becomes old row ``order[q]``."""
    b = a.copy()
    for q in range(order.shape[0]):
        a[q] = b[order[q]]


@njit(**NJIT)
def _permute_blocks(a, order, w):
    """:func:`_permute` of the blocks of ``w`` rows of ``a`` (the walls' rows of each grain)."""
    b = a.copy()
    for q in range(order.shape[0]):
        for k in range(w):
            a[q * w + k] = b[order[q] * w + k]


@njit(**NJIT)
def rebuild(pos, images, vel, omega, f, tq, radius, mass, species, ids, whist, wtouch, h,
            factor, skin, start, nbr, hist, touch, ref, zlo, zhi):
    """Wrap the grains, renumber them in cell order, build the half list (cutoff ``factor``
    (r_i + r_j) + ``skin``, ``factor`` the largest well r_c or 1) and carry the history over;
    ``ref`` becomes the positions. Returns (start, nbr (int32), code, hist, touch, status).

    The renumbering (grains sorted by cell, so that a grain's neighbours are near it in
    memory) permutes every per-grain array in place: ``pos``, ``images``, ``vel``, ``omega``,
    ``f``, ``tq``, ``radius``, ``mass``, ``species``, ``ids`` (the caller's index of each
    grain) and the walls' history rows ``whist``, ``wtouch`` (W per grain). The list is
    :func:`gelgrain._kernels.cells.build_sorted_half` (each pair once; a pair across a
    periodic face may be listed in the row of its higher grain); a box of fewer than 3 cells
    per direction keeps its order and takes :func:`gelgrain._kernels.cells.build_list`."""
    n = pos.shape[0]
    wrap_positions_serial(pos, images, h)
    if not z_range_ok(pos, zlo, zhi):
        return start, nbr, np.empty(0, np.int8), hist, touch, STATUS_LEFT_BOX
    inv = np.arange(n)
    rmax = (2.0 * factor * np.max(radius) if n > 0 else 0.0) + skin
    nc = cell_grid(h, rmax)
    cells = (rmax < 0.5 * np.min(perpendicular_widths(h)) and nc[0] >= 3 and nc[1] >= 3
             and nc[2] >= 3)
    if cells:
        _, cstart, order = _bin_particles(pos, h, nc)
        for q in range(n):
            inv[order[q]] = q
        _permute(pos, order)
        _permute(vel, order)
        _permute(omega, order)
        _permute(f, order)
        _permute(tq, order)
        _permute(images, order)
        _permute(radius, order)
        _permute(mass, order)
        _permute(species, order)
        _permute(ids, order)
        if n > 0 and wtouch.shape[0] > 0:
            nw = wtouch.shape[0] // n
            _permute_blocks(whist, order, nw)
            _permute_blocks(wtouch, order, nw)
        xd = np.empty((n, 4))
        for i in range(n):
            for a in range(3):
                xd[i, a] = pos[i, a]
            xd[i, 3] = radius[i]
        m = nbr.shape[0]
        # room for the last list's length and 1/8 more (or 1/4 more than an ideal gas's):
        # one pass of the builder, without its counting pass
        cap = m + m // 8 + 1024
        if m == 0:
            cap = half_pairs_estimate(xd, n, h, factor, skin) * 5 // 4 + 1024
        start2, _, nbr2, code2 = build_sorted_half(xd, h, nc, cstart, factor, skin, cap)
    else:
        start2, nb, code2, status = build_list(pos, 2.0 * radius, h, factor, skin, True)
        if status != 0:
            return start, nbr, code2, hist, touch, status
        nbr2 = nb.astype(np.int32)
    hist2, touch2 = transfer_history(start, nbr, hist, touch, inv, start2, nbr2)
    for i in range(n):
        for a in range(3):
            ref[i, a] = pos[i, a]
    return start2, nbr2, code2, hist2, touch2, 0


@njit(**NJIT_PAR)
def _open_pass(pos, vel, omega, f, tq, ref, mass, dtfm, dtirot, gravity, dt, drag):
    """The step's first pass: the half kick of v and w, the drift of x, the two largest
    squared displacements since the build, and f, tq reset to m g - m drag v and 0 for the
    step's forces. Returns (largest, second largest). In fixed blocks of rows (the result
    does not depend on the thread count: the top two are exact)."""
    n = pos.shape[0]
    nblk = 64
    part = np.zeros((nblk, 2))
    for c in prange(nblk):
        best = 0.0
        second = 0.0
        for i in range(c * n // nblk, (c + 1) * n // nblk):
            for a in range(3):
                vel[i, a] += dtfm[i] * f[i, a]
                pos[i, a] += dt * vel[i, a]
                omega[i, a] += dtirot[i] * tq[i, a]
                f[i, a] = mass[i] * gravity[a]
                tq[i, a] = 0.0
            if drag > 0.0:
                for a in range(3):
                    f[i, a] -= mass[i] * drag * vel[i, a]
            dx = pos[i, 0] - ref[i, 0]
            dy = pos[i, 1] - ref[i, 1]
            dz = pos[i, 2] - ref[i, 2]
            best, second = top_two(dx * dx + dy * dy + dz * dz, best, second)
        part[c, 0] = best
        part[c, 1] = second
    best = 0.0
    second = 0.0
    for c in range(nblk):
        for k in range(2):
            best, second = top_two(part[c, k], best, second)
    return best, second


@njit(**NJIT_PAR)
def _close_pass(vel, omega, f, tq, dtfm, dtirot):
    """The step's closing half kick of v and w."""
    n = vel.shape[0]
    nblk = 64
    for c in prange(nblk):
        for i in range(c * n // nblk, (c + 1) * n // nblk):
            for a in range(3):
                vel[i, a] += dtfm[i] * f[i, a]
                omega[i, a] += dtirot[i] * tq[i, a]


@njit(**NJIT)
def _kick_factors(radius, mass, dtf):
    """dt/2 / m and dt/2 / I of every grain (the same expressions, so the same bits, in every
    run)."""
    n = mass.shape[0]
    dtfm = np.empty(n)
    dtirot = np.empty(n)
    for i in range(n):
        dtfm[i] = dtf / mass[i]
        dtirot[i] = dtf / INERTIA / (radius[i] * radius[i] * mass[i])
    return dtfm, dtirot


@njit(**NJIT)
def run_steps(pos, images, vel, omega, f, tq, radius, mass, species, ids, nspecies, params,
              wparams, walls, gravity, h, factor, skin, dt, n_steps, setup, start, nbr, code,
              hist, touch, ref, whist, wtouch, zlo, zhi, drag, record, use_bonds, p_break, seed,
              step0, nchunks):
    """``n_steps`` velocity Verlet steps (LAMMPS ``fix nve/sphere``: v and w half kicks from
    f / m and tau / (2/5 m R^2), a drift of x), rebuilding the list when the two largest
    displacements since the last build add up to ``skin`` (:func:`rebuild`: the grains are
    renumbered then, every per-grain array permuted in place and ``ids`` with them).
    ``setup``: first compute the forces of the current state without advancing the history
    (as LAMMPS does at the start of a run). ``walls`` (W, NWALL) move each step
    (:func:`move_walls`, in place). ``drag`` [1/time]: a background damping force -m drag v
    (0: none). ``record``: keep the pair and wall forces of the last step. Returns (start,
    nbr, code, hist, touch, status, builds, rec (M, 3) pair forces on i, wrec (N, 3) wall
    forces; both (0, 3) unless ``record``). ``nchunks``: force chunks of the pair loop (see
    :func:`chunked_pair_forces`)."""
    n = pos.shape[0]
    dtf = 0.5 * dt
    nb = nchunks if nchunks > 1 else 0
    fbuf = np.zeros((max(nb, 1), n if nb else 0, 3))
    tbuf = np.zeros((max(nb, 1), n if nb else 0, 3))
    seen = np.zeros((max(nb, 1), n if nb else 0), np.int8)
    outl = np.empty((max(nb, 1), n if nb else 0), np.int32)
    rows = pair_rows(start)
    plist = np.empty(nbr.shape[0], np.int64)
    dtfm, dtirot = _kick_factors(radius, mass, dtf)
    t = shift_table(h)
    builds = 0
    rec = np.empty((nbr.shape[0] if record else 0, 3))
    wrec = np.empty((n if record else 0, 3))
    if setup:
        all_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
                   gravity, start, nbr, code, t, hist, touch, whist, wtouch, dt, False,
                   f, tq, rec, wrec, use_bonds, p_break, seed, step0, 0.0, fbuf, tbuf, seen,
                   outl, rows, plist, ids)
    skin2 = skin * skin
    for it in range(n_steps):
        # one pass: the half kick, the drift, the two largest displacements since the build
        # and the reset of the forces (the closing half kick stays a pass of its own: merged
        # with the next opening one, fastmath may sum the two as one and a run in parts would
        # differ in the last bit)
        best, second = _open_pass(pos, vel, omega, f, tq, ref, mass, dtfm, dtirot, gravity,
                                  dt, drag)
        u = np.sqrt(best) + np.sqrt(second)
        if u * u > skin2:
            start, nbr, code, hist, touch, status = rebuild(pos, images, vel, omega, f, tq,
                                                            radius, mass, species, ids, whist,
                                                            wtouch, h, factor, skin, start,
                                                            nbr, hist, touch, ref, zlo, zhi)
            if status != 0:
                return start, nbr, code, hist, touch, status, builds, rec, wrec
            builds += 1
            dtfm, dtirot = _kick_factors(radius, mass, dtf)
            rows = pair_rows(start)
            plist = np.empty(nbr.shape[0], np.int64)
            if record:
                rec = np.empty((nbr.shape[0], 3))
        # the walls move (positions at each force evaluation)
        move_walls(walls, dt)
        contact_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams,
                       walls, start, nbr, code, t, hist, touch, whist, wtouch, dt, True, f,
                       tq, rec, wrec, use_bonds, p_break, seed, step0 + it + 1, fbuf, tbuf,
                       seen, outl, rows, plist, ids)
        _close_pass(vel, omega, f, tq, dtfm, dtirot)
    return start, nbr, code, hist, touch, 0, builds, rec, wrec
