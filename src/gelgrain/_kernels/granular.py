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

Torques: tau_i = -l_i n x F_t, tau_j = -l_j n x F_t with lever arms l = R (LAMMPS's classic
styles; angular momentum then changes by (delta / r) del x F_t per contact) or l = R - delta/2
(the contact point, as LAMMPS ``pair granular``: angular momentum is conserved).

Rolling resistance (``k_r``, ``gamma_r``, ``mu_r``; LAMMPS ``rolling sds``, off where k_r =
gamma_r = 0) adds a torque from the rolling velocity R_eff (w_i - w_j) x n, R_eff = R_i R_j /
(R_i + R_j) (R_i on a wall), see :func:`_rolling`. Pairs of types with a well (k_att > 0,
typically coated-coated) attract with the engine's pair formula
(:func:`gelgrain._kernels.pair.pair_terms`: -k_att (r - s) for s <= r < r_c s) when not in
contact; in contact they are frictional as any other. With bond states (as
``_kernels/mechanics.py``) a well pair bonds when it touches, loses the bond beyond r_c s and,
while stretched, with probability dt / tau per step (the counter-based hash
:func:`gelgrain._kernels.mechanics.pair_uniform` of (seed, step, i, j): independent of the list
order), and attracts only while bonded.

History lives per entry of the half list (``hist`` (M, NHIST), ``touch`` (M,)); a pair that stops
touching forgets it. :func:`transfer_history` carries it from one list to the next by matching
(i, j) (the half list from :func:`gelgrain._kernels.cells.build_list` lists each pair once, with
i < j, so the key is unique). Parameters per pair of species are rows of a flat table
``params`` (S * S, NPARAM): k_n, k_t, gamma_n, gamma_t, mu, arm (0: radius, 1: contact
point), k_r, gamma_r, mu_r (rolling), k_att, r_c (the well), and for the walls' table the
column WALL_KT: 0 for the law above, 1 for the walls of LAMMPS 22 Jul 2025 (``fix wall/gran
hooke/history``, through its GranularModel classic path, scales the tangential spring by the
contact radius a = sqrt(delta R), and rescales the history on slip with the unscaled k_t; its
``pair gran/hooke/history`` does not).
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .._config import NJIT, NJIT_NP, NJIT_PAR
from .box import wrap_positions_serial
from .cells import build_list, shift_table, top_two
from .mechanics import pair_uniform
from .pair import pair_terms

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
NPARAM = 12
NHIST = 6  # tangential displacement (3), rolling displacement (3)

EPSILON = 1e-10  # LAMMPS gran_sub_mod's threshold for re-projecting the rolling history

TOUCHING = 1  # bits of an entry's ``touch``: in contact,
BONDED = 2  # and a coated pair's bond (with bond states)

INERTIA = 0.4  # I = 2/5 m R^2 (solid sphere; LAMMPS fix nve/sphere)

STATUS_LEFT_BOX = 4  # a grain left the allowed z range (the box is not periodic in z there)


@njit(**NJIT)
def pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start, nbr, code, t,
                hist, touch, dt, update, f, tq, rec, use_bonds, p_break, seed, step, r0, r1):
    """Add the contact forces and torques of the pairs listed in rows ``r0`` .. ``r1`` to
    ``f``, ``tq`` (N, 3).

    ``start``, ``nbr``, ``code``: a half CSR list (image codes, shift table ``t``). ``hist``
    (M, 3) and ``touch`` (M,) are the list entries' history, updated in place (``update``
    False: the forces of the current history, LAMMPS's setup pass). ``rec`` (M, 3) or (0, 3):
    where it has a row per entry, the force on i of each entry (0 where not touching).
    ``use_bonds``: bond states on the well pairs (bit BONDED of ``touch``, see the module
    doc), broken at probability ``p_break`` per step while stretched, by the hash of (``seed``,
    ``step``, i, j). Returns the number of contacts."""
    ncontact = 0
    record = rec.shape[0] == nbr.shape[0] and nbr.shape[0] > 0
    for i in range(r0, r1):
        xi = pos[i, 0]
        yi = pos[i, 1]
        zi = pos[i, 2]
        radi = radius[i]
        si = species[i]
        for p in range(start[i], start[i + 1]):
            j = nbr[p]
            k = code[p]
            delx = xi - (pos[j, 0] + t[k, 0])
            dely = yi - (pos[j, 1] + t[k, 1])
            delz = zi - (pos[j, 2] + t[k, 2])
            rsq = delx * delx + dely * dely + delz * delz
            radj = radius[j]
            radsum = radi + radj
            if rsq >= radsum * radsum:
                bonded = touch[p] & BONDED
                touch[p] = 0
                for c in range(NHIST):
                    hist[p, c] = 0.0
                fw = 0.0
                q = si * nspecies + species[j]
                ka = params[q, KA]
                if ka > 0.0:
                    rc = params[q, RC]
                    lim = rc * radsum
                    inwell = rsq < lim * lim
                    if use_bonds:
                        if not inwell:
                            bonded = 0
                        elif bonded != 0 and update and p_break > 0.0:
                            if pair_uniform(seed, step, i, j) < p_break:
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
                        f[j, 0] -= fw * delx
                        f[j, 1] -= fw * dely
                        f[j, 2] -= fw * delz
                if record:
                    rec[p, 0] = fw * delx
                    rec[p, 1] = fw * dely
                    rec[p, 2] = fw * delz
                continue
            ncontact += 1
            q = si * nspecies + species[j]
            kn = params[q, KN]
            kt = params[q, KT]
            gamman = params[q, GN]
            gammat = params[q, GT]
            xmu = params[q, MU]
            r = np.sqrt(rsq)
            rinv = 1.0 / r
            rsqinv = 1.0 / rsq
            vr1 = vel[i, 0] - vel[j, 0]
            vr2 = vel[i, 1] - vel[j, 1]
            vr3 = vel[i, 2] - vel[j, 2]
            vnnr = vr1 * delx + vr2 * dely + vr3 * delz
            vt1 = vr1 - delx * vnnr * rsqinv
            vt2 = vr2 - dely * vnnr * rsqinv
            vt3 = vr3 - delz * vnnr * rsqinv
            wr1 = (radi * omega[i, 0] + radj * omega[j, 0]) * rinv
            wr2 = (radi * omega[i, 1] + radj * omega[j, 1]) * rinv
            wr3 = (radi * omega[i, 2] + radj * omega[j, 2]) * rinv
            mi = mass[i]
            mj = mass[j]
            meff = mi * mj / (mi + mj)
            damp = meff * gamman * vnnr * rsqinv
            ccel = kn * (radsum - r) * rinv - damp
            vtr1 = vt1 - (delz * wr2 - dely * wr3)
            vtr2 = vt2 - (delx * wr3 - delz * wr1)
            vtr3 = vt3 - (dely * wr1 - delx * wr2)
            touch[p] = TOUCHING
            if use_bonds and params[q, KA] > 0.0:
                touch[p] = TOUCHING | BONDED
            s1 = hist[p, 0]
            s2 = hist[p, 1]
            s3 = hist[p, 2]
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
            fn = xmu * abs(ccel * r)
            if fs > fn:
                if shrmag != 0.0 and kt > 0.0:
                    c = fn / fs
                    s1 = c * (s1 + dt1 / kt) - dt1 / kt
                    s2 = c * (s2 + dt2 / kt) - dt2 / kt
                    s3 = c * (s3 + dt3 / kt) - dt3 / kt
                    fs1 *= c
                    fs2 *= c
                    fs3 *= c
                else:
                    fs1 = 0.0
                    fs2 = 0.0
                    fs3 = 0.0
            hist[p, 0] = s1
            hist[p, 1] = s2
            hist[p, 2] = s3
            fx = delx * ccel + fs1
            fy = dely * ccel + fs2
            fz = delz * ccel + fs3
            f[i, 0] += fx
            f[i, 1] += fy
            f[i, 2] += fz
            f[j, 0] -= fx
            f[j, 1] -= fy
            f[j, 2] -= fz
            if record:
                rec[p, 0] = fx
                rec[p, 1] = fy
                rec[p, 2] = fz
            tor1 = rinv * (dely * fs3 - delz * fs2)
            tor2 = rinv * (delz * fs1 - delx * fs3)
            tor3 = rinv * (delx * fs2 - dely * fs1)
            armi = radi
            armj = radj
            if params[q, ARM] != 0.0:
                half = 0.5 * (radsum - r)
                armi = radi - half
                armj = radj - half
            tq[i, 0] -= armi * tor1
            tq[i, 1] -= armi * tor2
            tq[i, 2] -= armi * tor3
            tq[j, 0] -= armj * tor1
            tq[j, 1] -= armj * tor2
            tq[j, 2] -= armj * tor3
            kr = params[q, KR]
            gr = params[q, GR]
            if kr > 0.0 or gr > 0.0:
                reff = radi * radj / radsum
                t1, t2, t3 = _rolling(hist, p, delx * rinv, dely * rinv, delz * rinv, reff,
                                      omega[i, 0] - omega[j, 0], omega[i, 1] - omega[j, 1],
                                      omega[i, 2] - omega[j, 2], kr, gr,
                                      params[q, MUR] * abs(ccel * r), dt, update)
                tq[i, 0] += t1
                tq[i, 1] += t2
                tq[i, 2] += t3
                tq[j, 0] -= t1
                tq[j, 1] -= t2
                tq[j, 2] -= t3
    return ncontact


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
        rolldotn = h1 * n1 + h2 * n2 + h3 * n3
        if abs(rolldotn) * kr > EPSILON * frcrit:
            rollmag = np.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
            h1 -= rolldotn * n1
            h2 -= rolldotn * n2
            h3 -= rolldotn * n3
            prjmag = np.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
            sc = rollmag / prjmag if prjmag > 0.0 else 0.0
            h1 *= sc
            h2 *= sc
            h3 *= sc
        h1 += dt * vr1
        h2 += dt * vr2
        h3 += dt * vr3
    fr1 = -kr * h1 - gr * vr1
    fr2 = -kr * h2 - gr * vr2
    fr3 = -kr * h3 - gr * vr3
    magfr = np.sqrt(fr1 * fr1 + fr2 * fr2 + fr3 * fr3)
    if magfr > frcrit:
        rollmag = np.sqrt(h1 * h1 + h2 * h2 + h3 * h3)
        if rollmag != 0.0 and kr > 0.0:
            c = frcrit / magfr
            fr1 *= c
            fr2 *= c
            fr3 *= c
            h1 = -(fr1 + gr * vr1) / kr
            h2 = -(fr2 + gr * vr2) / kr
            h3 = -(fr3 + gr * vr3) / kr
        else:
            fr1 = 0.0
            fr2 = 0.0
            fr3 = 0.0
    hist[p, 3] = h1
    hist[p, 4] = h2
    hist[p, 5] = h3
    return (reff * (n2 * fr3 - n3 * fr2), reff * (n3 * fr1 - n1 * fr3),
            reff * (n1 * fr2 - n2 * fr1))


@njit(**NJIT)
def wall_forces(pos, vel, omega, radius, mass, species, walls, wparams, whist, wtouch, dt,
                update, f, tq, rec):
    """Add the forces and torques of the planes ``walls`` (W, 9: a point, the unit normal
    towards the grains, the velocity) to ``f``, ``tq``, with LAMMPS ``fix wall/gran
    hooke/history`` semantics (a plane of radius 0, m_eff = m_i, contact while the distance d
    = (x - p) . n to the plane is below R in magnitude, both sides as LAMMPS's ``zplane``);
    ``wparams`` (S, NPARAM) per species, ``whist`` (N W, NHIST) and ``wtouch`` (N W,) the
    history of each grain's contact with each wall (row i W + w); ``rec`` (N, 3) or (0, 3):
    where given, each grain's total wall force. Returns the contacts."""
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
            vr1 = vel[i, 0] - walls[w, 6]
            vr2 = vel[i, 1] - walls[w, 7]
            vr3 = vel[i, 2] - walls[w, 8]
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
            fscrit = abs(fntot) * xmu
            damp = meff * gammat
            wtouch[p] = TOUCHING
            s1 = whist[p, 0]
            s2 = whist[p, 1]
            s3 = whist[p, 2]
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
            ks = kt
            if wparams[si, WALL_KT] != 0.0:
                ks = kt * np.sqrt(delta * radi)
            fs1 = -ks * s1 - damp * vtr1
            fs2 = -ks * s2 - damp * vtr2
            fs3 = -ks * s3 - damp * vtr3
            magfs = np.sqrt(fs1 * fs1 + fs2 * fs2 + fs3 * fs3)
            if magfs > fscrit:
                if shrmag != 0.0 and kt > 0.0:
                    c = fscrit / magfs
                    fs1 *= c
                    fs2 *= c
                    fs3 *= c
                    # the elastic part of the capped force, over k_t unscaled (as LAMMPS)
                    s1 = -(fs1 + damp * vtr1) / kt
                    s2 = -(fs2 + damp * vtr2) / kt
                    s3 = -(fs3 + damp * vtr3) / kt
                else:
                    fs1 = 0.0
                    fs2 = 0.0
                    fs3 = 0.0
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
            if kr > 0.0 or gr > 0.0:
                t1, t2, t3 = _rolling(whist, p, n1, n2, n3, radi, omega[i, 0], omega[i, 1],
                                      omega[i, 2], kr, gr, wparams[si, MUR] * abs(fntot), dt,
                                      update)
                tq[i, 0] += t1
                tq[i, 1] += t2
                tq[i, 2] += t3
    return ncontact


@njit(**NJIT)
def transfer_history(start, nbr, hist, touch, start2, nbr2):
    """History (M2, NHIST) and touch flags (M2,) of the list (``start2``, ``nbr2``) from those
    of (``start``, ``nbr``) by matching (i, j): a pair listed in both keeps its history and
    bond, a new pair starts from zero (a bonded pair is within r_c s, inside every list)."""
    n = start2.shape[0] - 1
    m2 = nbr2.shape[0]
    hist2 = np.zeros((m2, NHIST))
    touch2 = np.zeros(m2, np.int8)
    for i in range(n):
        lo = start[i]
        hi = start[i + 1]
        for p in range(start2[i], start2[i + 1]):
            j = nbr2[p]
            for q in range(lo, hi):
                if nbr[q] == j:
                    if touch[q] != 0:
                        touch2[p] = touch[q]
                        for c in range(NHIST):
                            hist2[p, c] = hist[q, c]
                    break
    return hist2, touch2


@njit(**NJIT)
def all_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
               gravity, start, nbr, code, t, hist, touch, whist, wtouch, dt, update, f,
               tq, rec, wrec, use_bonds, p_break, seed, step, drag, fbuf, tbuf):
    """``f`` = m g - m drag v, ``tq`` = 0, then the walls and the pair contacts added (one
    pass over the grains before the pairs; LAMMPS adds pair, gravity, wall: the same terms,
    summed in another order). The pairs go through :func:`chunked_pair_forces` with the
    buffers ``fbuf``, ``tbuf`` (C, N, 3) where C > 1. Returns (pair, wall) contact counts."""
    n = pos.shape[0]
    for i in range(n):
        for a in range(3):
            f[i, a] = mass[i] * gravity[a]
            tq[i, a] = 0.0
        if drag > 0.0:
            for a in range(3):
                f[i, a] -= mass[i] * drag * vel[i, a]
    nwall = 0
    if walls.shape[0] > 0:
        nwall = wall_forces(pos, vel, omega, radius, mass, species, walls, wparams, whist,
                            wtouch, dt, update, f, tq, wrec)
    if fbuf.shape[0] > 1:
        npair = chunked_pair_forces(pos, vel, omega, radius, mass, species, nspecies, params,
                                    start, nbr, code, t, hist, touch, dt, update, f, tq, rec,
                                    use_bonds, p_break, seed, step, fbuf, tbuf)
    else:
        npair = pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start,
                            nbr, code, t, hist, touch, dt, update, f, tq, rec, use_bonds,
                            p_break, seed, step, 0, n)
    return npair, nwall


@njit(**NJIT_PAR)
def chunked_pair_forces(pos, vel, omega, radius, mass, species, nspecies, params, start, nbr,
                        code, t, hist, touch, dt, update, f, tq, rec, use_bonds, p_break, seed,
                        step, fbuf, tbuf):
    """:func:`pair_forces` over C = ``fbuf.shape[0]`` chunks of rows with about equal numbers
    of entries, each into its own buffers ``fbuf[c]``, ``tbuf[c]`` (N, 3), run in parallel,
    then added to ``f``, ``tq`` in chunk order: C is fixed by the machine and N
    (``_config.force_chunks``), never by the thread count, so the result is bitwise the same
    for any number of threads. Each entry's history belongs to its row's chunk."""
    n = pos.shape[0]
    nc = fbuf.shape[0]
    m = nbr.shape[0]
    bounds = np.empty(nc + 1, np.int64)
    bounds[0] = 0
    bounds[nc] = n
    row = 0
    for c in range(1, nc):
        target = (m * c) // nc
        while row < n and start[row] < target:
            row += 1
        bounds[c] = row
    counts = np.zeros(nc, np.int64)
    for c in prange(nc):
        fb = fbuf[c]
        tb = tbuf[c]
        for i in range(n):
            for a in range(3):
                fb[i, a] = 0.0
                tb[i, a] = 0.0
        counts[c] = pair_forces(pos, vel, omega, radius, mass, species, nspecies, params,
                                start, nbr, code, t, hist, touch, dt, update, fb, tb, rec,
                                use_bonds, p_break, seed, step, bounds[c], bounds[c + 1])
    for i in prange(n):
        for c in range(nc):
            for a in range(3):
                f[i, a] += fbuf[c, i, a]
                tq[i, a] += tbuf[c, i, a]
    total = 0
    for c in range(nc):
        total += counts[c]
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
def rebuild(pos, images, h, diam, factor, skin, start, nbr, hist, touch, ref, zlo, zhi):
    """Wrap the grains, build the half list (cutoff ``factor`` (d_i + d_j)/2 + ``skin``,
    ``factor`` the largest well r_c or 1) and carry the history over; ``ref`` becomes the
    positions. Returns (start, nbr, code, hist, touch, status)."""
    wrap_positions_serial(pos, images, h)
    if not z_range_ok(pos, zlo, zhi):
        return start, nbr, np.empty(0, np.int8), hist, touch, STATUS_LEFT_BOX
    start2, nbr2, code2, status = build_list(pos, diam, h, factor, skin, True)
    if status != 0:
        return start, nbr, code2, hist, touch, status
    hist2, touch2 = transfer_history(start, nbr, hist, touch, start2, nbr2)
    for i in range(pos.shape[0]):
        for a in range(3):
            ref[i, a] = pos[i, a]
    return start2, nbr2, code2, hist2, touch2, 0


@njit(**NJIT)
def run_steps(pos, images, vel, omega, f, tq, radius, mass, species, nspecies, params, wparams,
              walls, gravity, h, factor, skin, dt, n_steps, setup, start, nbr, code,
              hist,
              touch, ref, whist, wtouch, zlo, zhi, drag, record, use_bonds, p_break, seed,
              step0, nchunks):
    """``n_steps`` velocity Verlet steps (LAMMPS ``fix nve/sphere``: v and w half kicks from
    f / m and tau / (2/5 m R^2), a drift of x), rebuilding the list when the two largest
    displacements since the last build add up to ``skin``. ``setup``: first compute the
    forces of the current state without advancing the history (as LAMMPS does at the start of
    a run). ``walls`` (W, 9) move by their velocities each step (updated in place).
    ``drag`` [1/time]: a background damping force -m drag v (0: none). ``record``:
    keep the pair and wall forces of the last step. Returns (start, nbr, code, hist, touch,
    status, builds, rec (M, 3) pair forces on i, wrec (N, 3) wall forces; both (0, 3)
    unless ``record``). ``nchunks``: force chunks of the pair loop (see
    :func:`chunked_pair_forces`)."""
    n = pos.shape[0]
    dtf = 0.5 * dt
    nb = nchunks if nchunks > 1 else 0
    fbuf = np.empty((max(nb, 1), n if nb else 0, 3))
    tbuf = np.empty((max(nb, 1), n if nb else 0, 3))
    diam = 2.0 * radius
    t = shift_table(h)
    builds = 0
    rec = np.empty((nbr.shape[0] if record else 0, 3))
    wrec = np.empty((n if record else 0, 3))
    if setup:
        all_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
                   gravity, start, nbr, code, t, hist, touch, whist, wtouch, dt, False,
                   f, tq, rec, wrec, use_bonds, p_break, seed, step0, 0.0, fbuf, tbuf)
    skin2 = skin * skin
    for it in range(n_steps):
        # one pass: the half kick, the drift and the two largest displacements since the
        # build (the closing half kick stays a pass of its own: merged with the next opening
        # one, fastmath may sum the two as one and a run in parts would differ in the last bit)
        best = 0.0
        second = 0.0
        for i in range(n):
            dtfm = dtf / mass[i]
            dtirot = dtf / INERTIA / (radius[i] * radius[i] * mass[i])
            for a in range(3):
                vel[i, a] += dtfm * f[i, a]
                pos[i, a] += dt * vel[i, a]
                omega[i, a] += dtirot * tq[i, a]
            dx = pos[i, 0] - ref[i, 0]
            dy = pos[i, 1] - ref[i, 1]
            dz = pos[i, 2] - ref[i, 2]
            best, second = top_two(dx * dx + dy * dy + dz * dz, best, second)
        u = np.sqrt(best) + np.sqrt(second)
        if u * u > skin2:
            start, nbr, code, hist, touch, status = rebuild(pos, images, h, diam, factor, skin,
                                                            start, nbr, hist, touch, ref, zlo,
                                                            zhi)
            if status != 0:
                return start, nbr, code, hist, touch, status, builds, rec, wrec
            builds += 1
            if record:
                rec = np.empty((nbr.shape[0], 3))
        # the walls move with their velocities (positions at each force evaluation)
        for w in range(walls.shape[0]):
            for a in range(3):
                walls[w, a] += dt * walls[w, 6 + a]
        all_forces(pos, vel, omega, radius, mass, species, nspecies, params, wparams, walls,
                   gravity, start, nbr, code, t, hist, touch, whist, wtouch, dt, True,
                   f, tq, rec, wrec, use_bonds, p_break, seed, step0 + it + 1, drag, fbuf,
                   tbuf)
        for i in range(n):
            dtfm = dtf / mass[i]
            dtirot = dtf / INERTIA / (radius[i] * radius[i] * mass[i])
            for a in range(3):
                vel[i, a] += dtfm * f[i, a]
                omega[i, a] += dtirot * tq[i, a]
    return start, nbr, code, hist, touch, 0, builds, rec, wrec
