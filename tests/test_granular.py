"""Frictional granular dynamics: LAMMPS gran/hooke/history agreement and analytic checks."""


import numpy as np
import pytest

from gelgrain import Box
from gelgrain.granular import (
    GranularState,
    HookeHistory,
    TimeStepError,
    Wall,
    angular_momentum,
    contact_forces,
    contact_time,
    gamma_from_restitution,
    hertz_contact_time,
    kinetic_energy,
    potential_energy,
    run,
)
from gelgrain.io.lammps_granular import data_file_text, input_commands

from .test_lammps_export import _lammps_module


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


def _lammps_run(tmp_path, state, model, dt, n_steps, g, floor, ceiling=None):
    """Run the state in LAMMPS (the deck of gelgrain.io.lammps_granular); returns x
    (unwrapped), v, omega, f, torque in gelgrain's order."""
    lammps = _lammps_module()
    data = tmp_path / "grains.data"
    data.write_text(data_file_text(state))
    cmds = input_commands(model, state, data, dt=dt, n_steps=n_steps, gravity=g, floor=floor,
                          ceiling=ceiling)
    lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    try:
        for cmd in cmds:
            lmp.command(cmd)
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
        h = state.box.to_matrix()
        out["x"] = out["x"] + np.stack([ix * h[0, 0], iy * h[1, 1], np.zeros_like(ix)], axis=1)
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
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=0, g=0.01, floor=0.0)
    assert np.count_nonzero(np.any(tq != 0, axis=1)) > 100
    assert _rel(f, ref["f"]) < 1e-12
    assert _rel(tq, ref["torque"]) < 1e-12
    one = run(st, m, dt=0.02, n_steps=1, gravity=(0, 0, -0.01), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=1, g=0.01, floor=0.0)
    assert _rel(one.forces, ref["f"]) < 1e-12
    assert _rel(one.torques, ref["torque"]) < 1e-12
    assert _rel(one.omegas, ref["omega"]) < 1e-12


def test_pour_trajectory_matches_lammps(tmp_path):
    """300 grains of two sizes and densities falling onto the floor, 500 steps: contacts
    form, slide and end, the list is rebuilt; positions, velocities and spins as LAMMPS's."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _model(**PARAMS)
    out = run(st, m, dt=0.02, n_steps=500, gravity=(0, 0, -0.02), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=500, g=0.02, floor=0.0)
    e = out._engine
    assert out.list_builds >= 5
    assert np.count_nonzero(e["wtouch"]) > 20
    assert len(out.contacts()[0]) > 300
    assert _rel(out.unwrapped_positions(), ref["x"]) < 1e-8
    assert _rel(out.velocities, ref["v"]) < 1e-8
    assert _rel(out.omegas, ref["omega"]) < 1e-8


def _pair_state(v0, types=(0, 0), density=(1.0, 1.0), d=(1.0, 1.0), omega=None):
    """Two grains approaching head-on along x in a large box, without gravity."""
    box = Box(12.0, 12.0, 12.0)
    pos = [[-0.5 * d[0] - 0.2, 0.0, 0.0], [0.5 * d[1] + 0.2, 0.0, 0.0]]
    vel = [[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]]
    return GranularState(box, pos, d, np.array(types), density=list(density), velocities=vel,
                         omegas=omega)


@pytest.mark.parametrize("e, types", [(0.5, (0, 0)), (0.8, (0, 1)), (0.2, (1, 1))])
def test_head_on_collision_returns_restitution(e, types):
    """e = exp(-gamma_n t_c / 2) for a Hooke contact with viscous damping; gamma_n is set
    from e for the two types' grains (different densities and sizes)."""
    # each type's grains of one size: the gamma_n set from e is that of this pair
    size = (1.0, 1.2)
    st = _pair_state(0.1, types, density=(1.0, 2.5), d=(size[types[0]], size[types[1]]))
    model = HookeHistory(kn=1.0, restitution=e, mu=0.5)
    m = st.masses
    meff = m[0] * m[1] / (m[0] + m[1])
    pair, _ = model.tables(st.types, st.type_masses())
    tc = contact_time(1.0, pair[types[0] * 2 + types[1], 2], meff)
    for frac in (200, 400):
        dt = tc / frac
        out = run(st, model, dt=dt, n_steps=int((4.0 / 0.1 + 2 * tc) / dt))
        assert len(out.contacts()[0]) == 0
        v = out.velocities
        err = abs((v[1, 0] - v[0, 0]) / 0.1 - e)
        # the dashpot force jumps where the contact starts and ends, between steps: an
        # impulse error up to m_eff gamma_n v dt, so |de| < gamma_n dt (first order)
        gn = pair[types[0] * 2 + types[1], 2]
        assert err < gn * dt
        # head-on: no tangential force, no spin
        assert np.all(out.omegas == 0.0)
        np.testing.assert_allclose(m @ v, m @ st.velocities, rtol=0, atol=1e-15)


def test_gamma_from_restitution_roundtrip():
    for e in (0.1, 0.5, 0.9):
        g = gamma_from_restitution(e, 2.0, 0.3)
        tc = contact_time(2.0, g, 0.3)
        assert np.isclose(np.exp(-0.5 * g * tc), e, rtol=1e-14)
    assert gamma_from_restitution(1.0, 1.0, 1.0) == 0.0


def _incline_run(theta, mu, n_chunks=40, steps=100):
    """A sphere resting on the floor under gravity tilted by theta; x(t) of its centre."""
    g0 = 1e-3
    grav = (g0 * np.sin(theta), 0.0, -g0 * np.cos(theta))
    model = HookeHistory(kn=1.0, restitution=0.3, mu=mu)
    r = 0.5
    m = np.pi / 6.0
    delta = m * g0 * np.cos(theta) / 1.0
    st = GranularState(Box(10.0, 10.0, 10.0), [[0.0, 0.0, r - delta]], [2 * r], [0])
    dt = 0.02
    xs, ws = [], []
    for _ in range(n_chunks):
        st = run(st, model, dt=dt, n_steps=steps, gravity=grav, floor=0.0)
        xs.append(st.unwrapped_positions()[0, 0])
        ws.append(st.omegas[0, 1])
    t = dt * steps * np.arange(1, n_chunks + 1)
    return t, np.array(xs), np.array(ws), g0


@pytest.mark.parametrize("tan_theta, mu, rolling", [(0.3, 0.2, True), (1.2, 0.2, False),
                                                    (0.5, 0.5, True), (0.75, 0.2, False)])
def test_sphere_on_incline_rolls_or_slides(tan_theta, mu, rolling):
    """Without rolling resistance a sphere rolls without slipping for tan theta < 7/2 mu,
    a = 5/7 g sin theta, and slides above, a = g (sin theta - mu cos theta) with spin-up
    dw/dt = 5 mu g cos theta / (2 R)."""
    theta = np.arctan(tan_theta)
    t, x, w, g0 = _incline_run(theta, mu)
    # fit over the second half (the tangential spring's start-up transient is damped)
    sel = t > t[-1] / 2
    a = 2.0 * np.polyfit(t[sel], x[sel], 2)[0]
    if rolling:
        expected = 5.0 / 7.0 * g0 * np.sin(theta)
        # rolling without slip: the contact point is at rest, v_x = w_y R
        assert np.isclose(np.polyfit(t[sel], w[sel], 1)[0] * 0.5, expected, rtol=1e-9)
    else:
        expected = g0 * (np.sin(theta) - mu * np.cos(theta))
        alpha = np.polyfit(t[sel], w[sel], 1)[0]
        assert np.isclose(alpha, 5.0 * mu * g0 * np.cos(theta) / (2.0 * 0.5), rtol=1e-9)
    assert np.isclose(a, expected, rtol=1e-9)


def _cluster(seed=3, vel=0.05, omega=0.1):
    """A 4 x 4 x 4 cluster of touching grains in the middle of a large box (no periodic
    contacts)."""
    rng = np.random.default_rng(seed)
    g = np.arange(4) - 1.5
    pos = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3) * 0.97
    n = pos.shape[0]
    d = rng.uniform(0.95, 1.05, n)
    return GranularState(Box(14.0, 14.0, 14.0), pos, d, (rng.random(n) < 0.5).astype(int),
                         density=[1.0, 1.4], velocities=rng.normal(0, vel, (n, 3)),
                         omegas=rng.normal(0, omega, (n, 3)))


def test_energy_conserved_without_damping_and_friction():
    """Hooke springs, gravity and the floor, gamma = mu = 0: velocity Verlet keeps the energy
    to O(dt^2) (no drift), and spins never change."""
    st = _lattice_state(120, 5.0, 1.16, seed=4, z0=0.6, vel=0.02)
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.0)
    grav = (0.0, 0.0, -0.005)

    def energy(s):
        return sum(kinetic_energy(s)) + potential_energy(s, model, grav, floor=0.0)

    e0 = energy(st)
    devs = []
    dts = (0.04, 0.02, 0.01)
    for dt in dts:
        s = st
        dev = 0.0
        for _ in range(80):
            s = run(s, model, dt=dt, n_steps=round(0.2 / dt), gravity=grav, floor=0.0)
            dev = max(dev, abs(energy(s) - e0))
        np.testing.assert_array_equal(s.omegas, st.omegas)
        devs.append(dev)
    assert len(s.contacts()[0]) > 20
    assert devs[-1] < 1e-6 * abs(e0)
    # second order: the largest deviation goes as dt^2 (a noisy maximum over a chaotic run)
    order = np.polyfit(np.log(dts), np.log(devs), 1)[0]
    assert 1.7 < order < 2.3


@pytest.mark.parametrize("contact_torque", [True, False])
def test_angular_momentum_of_a_free_cluster(contact_torque):
    """Friction and damping on, no gravity or floor: linear momentum is conserved to
    rounding; angular momentum too with the torque arm at the contact point, and not with
    LAMMPS's classic arm R (it changes by (delta / r) del x F_t per contact)."""
    st = _cluster()
    # converging: many frictional collisions before the cluster flies apart
    st.velocities -= 0.05 * st.positions
    model = HookeHistory(kn=1.0, restitution=0.5, mu=0.5, contact_torque=contact_torque)
    l0 = angular_momentum(st)
    p0 = st.masses @ st.velocities
    out = run(st, model, dt=0.02, n_steps=1000)
    assert np.abs(out.omegas - st.omegas).max() > 1e-2
    np.testing.assert_allclose(out.masses @ out.velocities, p0, rtol=0, atol=1e-13)
    dl = np.abs(angular_momentum(out) - l0).max()
    scale = np.abs(l0).max()
    if contact_torque:
        assert dl < 1e-12 * scale
    else:
        assert dl > 1e-6 * scale


def test_coulomb_cap_on_every_contact_at_every_step():
    """A pile on the floor under gravity tilted beyond the angle of friction flows: at every
    step every pair and floor force, split into normal and tangential parts at the grains'
    positions, has |F_t| <= mu |F_n|, and many contacts slide."""
    mu = 0.3
    st = _lattice_state(150, 5.0, 1.0, seed=6, z0=0.55, vel=0.02, omega=0.0)
    model = HookeHistory(kn=1.0, restitution=0.5, mu=mu)
    grav = (0.01 * np.sin(0.6), 0.0, -0.01 * np.cos(0.6))
    h = st.box.to_matrix()
    sliding = 0
    for _ in range(150):
        st = run(st, model, dt=0.02, n_steps=2, gravity=grav, floor=0.0, record=True)
        pairs, fp, fw = st.last_pair_forces
        d = st.positions[pairs[:, 0]] - st.positions[pairs[:, 1]]
        d -= np.rint(d / np.diag(h)) * np.diag(h)
        n = d / np.linalg.norm(d, axis=1)[:, None]
        fn = np.sum(fp * n, axis=1)
        ft = np.linalg.norm(fp - fn[:, None] * n, axis=1)
        assert np.all(ft <= mu * np.abs(fn) * (1 + 1e-12) + 1e-300)
        sliding += np.count_nonzero(ft > mu * np.abs(fn) * (1 - 1e-9))
        ftw = np.linalg.norm(fw[:, :2], axis=1)
        assert np.all(ftw <= mu * np.abs(fw[:, 2]) * (1 + 1e-12) + 1e-300)
    assert sliding > 100


def test_restart_is_bit_identical_and_input_unchanged():
    st = _lattice_state(100, 5.0, 1.0, seed=7, z0=0.55)
    before = st.positions.copy()
    model = HookeHistory(kn=1.0, restitution=0.5, mu=0.4)
    kw = dict(dt=0.02, gravity=(0, 0, -0.02), floor=0.0)
    one = run(st, model, n_steps=300, **kw)
    two = run(run(st, model, n_steps=120, **kw), model, n_steps=180, **kw)
    np.testing.assert_array_equal(st.positions, before)
    assert st.forces is None
    for name in ("positions", "velocities", "omegas", "forces", "torques", "images"):
        np.testing.assert_array_equal(getattr(one, name), getattr(two, name))
    assert one.step == two.step == 300


def test_time_step_checked_against_contact_time():
    st = _pair_state(0.1)
    model = HookeHistory(kn=1.0, restitution=0.5)
    meff = st.masses[0] / 2
    tc = contact_time(1.0, model.tables(st.types, st.type_masses())[0][0, 2], meff)
    run(st, model, dt=0.099 * tc, n_steps=1)
    with pytest.raises(TimeStepError, match="t_c / 10"):
        run(st, model, dt=0.101 * tc, n_steps=1)


def test_history_survives_rebuilds_and_ends_with_contact():
    """An oblique frictional collision: with a small skin the list is rebuilt during the
    contact, and the outcome is the one without rebuilds (the history is carried by (i, j));
    after the grains part, no contact and no history is left."""
    st = _pair_state(0.1, omega=[[0.0, 0.0, 0.3], [0.0, 0.0, -0.1]])
    st.positions[1, 1] = 0.4
    model = HookeHistory(kn=1.0, restitution=0.7, mu=0.8)
    mid = run(st, model, dt=0.01, n_steps=520, skin=1.0)
    assert mid.list_builds == 0
    pairs, shear = mid.contacts()
    assert pairs.tolist() == [[0, 1]] and np.linalg.norm(shear) > 1e-3
    wide = run(mid, model, dt=0.01, n_steps=600, skin=1.0)
    small = run(mid, model, dt=0.01, n_steps=600, skin=0.01)
    assert wide.list_builds == 0 and small.list_builds >= 3
    assert np.abs(wide.omegas - st.omegas).max() > 1e-3
    np.testing.assert_allclose(small.velocities, wide.velocities, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(small.omegas, wide.omegas, rtol=1e-12, atol=1e-15)
    assert len(small.contacts()[0]) == 0
    assert np.all(small._engine["hist"] == 0.0)


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="restitution"):
        HookeHistory(gamma_n=0.1, restitution=0.5)
    with pytest.raises(ValueError, match="mu"):
        HookeHistory(mu=-1.0)
    with pytest.raises(ValueError, match="unknown parameter"):
        HookeHistory(pair_params={("uncoated", "coated"): {"k": 1.0}})
    with pytest.raises(ValueError, match="floor_tangential"):
        HookeHistory(floor_tangential="x")
    st = _pair_state(0.1)
    with pytest.raises(ValueError, match="is not one of"):
        run(st, HookeHistory(pair_params={("sand", "coated"): {"mu": 0.1}}), dt=0.01,
            n_steps=1)


def _ball_on_floor(theta=0.0, v0=0.0, g0=1e-3):
    r = 0.5
    m = np.pi / 6.0
    delta = m * g0 * np.cos(theta)
    st = GranularState(Box(10.0, 10.0, 10.0), [[0.0, 0.0, r - delta]], [2 * r], [0],
                       velocities=[[v0, 0.0, 0.0]], omegas=[[0.0, v0 / r, 0.0]])
    return st, (g0 * np.sin(theta), 0.0, -g0 * np.cos(theta))


ROLL = dict(kn=1.0, restitution=0.3, mu=0.5, k_roll=1.0, gamma_roll=1.0)


def test_rolling_resistance_stops_a_ball_where_predicted():
    """A ball rolling on the floor with rolling friction mu_r: the resistive torque
    mu_r m g R takes (7/10) m v0^2 in a distance s = 7 v0^2 / (10 mu_r g); then it rests."""
    v0, mu_r = 0.02, 0.02
    st, grav = _ball_on_floor(v0=v0)
    model = HookeHistory(mu_roll=mu_r, **ROLL)
    out = run(st, model, dt=0.02, n_steps=80000, gravity=grav, floor=0.0)
    s = out.unwrapped_positions()[0, 0]
    assert np.isclose(s, 7.0 * v0**2 / (10.0 * mu_r * 1e-3), rtol=1e-3)
    assert abs(out.velocities[0, 0]) < 1e-6 * v0
    # without rolling resistance it rolls on at v0
    free = run(st, HookeHistory(**{**ROLL, "k_roll": 0.0, "gamma_roll": 0.0}), dt=0.02,
               n_steps=2000, gravity=grav, floor=0.0)
    assert np.isclose(free.velocities[0, 0], v0, rtol=1e-6)


@pytest.mark.parametrize("tan_theta", [0.05, 0.2])
def test_rolling_resistance_on_incline(tan_theta):
    """On a plane tilted by theta a ball with mu_r = 0.1 comes to rest for tan theta < mu_r,
    held by the springs (k_t xi_t = m g sin theta at the contact, and R k_r xi_r = R m g
    sin theta the rolling torque), and rolls with a = 5/7 g (sin theta - mu_r cos theta)
    above."""
    mu_r = 0.1
    theta = np.arctan(tan_theta)
    st, grav = _ball_on_floor(theta)
    model = HookeHistory(mu_roll=mu_r, **ROLL)
    if tan_theta < mu_r:
        out = run(st, model, dt=0.02, n_steps=6000, gravity=grav, floor=0.0)
        load = st.masses[0] * 1e-3 * np.sin(theta)
        xi = out._engine["whist"][0]
        # tangential, rolling displacements, twist angle
        np.testing.assert_allclose(xi, [load / (2.0 / 7.0), 0, 0, load / 1.0, 0, 0, 0],
                                   rtol=1e-9, atol=1e-15)
        assert np.abs(out.velocities).max() < 1e-13
        return
    xs = []
    for _ in range(40):
        st = run(st, model, dt=0.02, n_steps=100, gravity=grav, floor=0.0)
        xs.append(st.unwrapped_positions()[0, 0])
    t = 2.0 * np.arange(1, 41)
    sel = t > 40
    a = 2.0 * np.polyfit(t[sel], np.array(xs)[sel], 2)[0]
    assert np.isclose(a, 5.0 / 7.0 * 1e-3 * (np.sin(theta) - mu_r * np.cos(theta)), rtol=1e-6)


def test_coated_well_force_is_minus_gradient_and_conserves_energy():
    """Coated pairs out of contact attract, -k_att (r - s) for s <= r < r_c s (the engine's
    pair formula): forces match -dU/dx by central differences, and without damping and
    friction a bound pair's energy is conserved."""
    well = {("coated", "coated"): {"k_att": 0.05, "r_c": 1.1}}
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.0, pair_params=well)
    rng = np.random.default_rng(8)
    st = _cluster(seed=8, vel=0.0, omega=0.0)
    st.positions = st.positions * 1.07 + rng.normal(0, 0.02, st.positions.shape)
    st.typeid[:] = (rng.random(st.n) < 0.7).astype(np.int64)
    f, _ = contact_forces(st, model)
    # the well is in use, and only between coated grains
    p = st.positions
    d = np.linalg.norm(p[:, None] - p[None], axis=2)
    s = 0.5 * (st.diameters[:, None] + st.diameters[None])
    cc = (st.typeid[:, None] == 1) & (st.typeid[None] == 1)
    assert np.count_nonzero(np.triu(cc & (d > s) & (d < 1.1 * s), 1)) > 20
    h = 1e-6
    for i in rng.choice(st.n, 8, replace=False):
        for a in range(3):
            plus, minus = st.copy(), st.copy()
            plus.positions[i, a] += h
            minus.positions[i, a] -= h
            num = -(potential_energy(plus, model) - potential_energy(minus, model)) / (2 * h)
            assert abs(num - f[i, a]) < 1e-7, (i, a, num, f[i, a])
    # two coated grains just outside contact, pulled together, bounce in the well
    pair = _pair_state(0.0, types=(1, 1))
    pair.positions[1, 0] = pair.positions[0, 0] + 1.06
    out, es, ds = pair, [], []
    for _ in range(50):
        out = run(out, model, dt=0.02, n_steps=40)
        es.append(sum(kinetic_energy(out)) + potential_energy(out, model))
        ds.append(out.positions[1, 0] - out.positions[0, 0])
    depth = 0.5 * 0.05 * 0.06**2  # the well's energy at the start
    assert np.ptp(es) < 1e-3 * depth
    assert min(ds) < 1.0 and max(ds) < 1.1


def test_lammps_deck_refuses_what_gran_hooke_history_cannot_say(tmp_path):
    st = _pair_state(0.1, types=(0, 1), density=(1.0, 2.0))
    for model, match in [(HookeHistory(k_roll=1.0), "k_roll"),
                         (HookeHistory(contact_torque=True), "contact_torque"),
                         (HookeHistory(pair_params={("coated", "coated"): {"mu": 0.1}}),
                          "differ"),
                         (HookeHistory(restitution=0.5), "differ")]:
        with pytest.raises(ValueError, match=match):
            input_commands(model, st, tmp_path / "x.data", dt=0.01, n_steps=1)
    cmds = input_commands(HookeHistory(gamma_n=0.5), st, tmp_path / "x.data", dt=0.01,
                          n_steps=3, gravity=0.1, floor=-2.0)
    assert "pair_style gran/hooke/history 1.0 0.2857142857142857 0.5 0.25 0.5 1" in cmds
    assert cmds[-1] == "run 3"


WELL = {("coated", "coated"): {"k_att": 0.05, "r_c": 1.1}}


def test_bonds_form_on_contact_and_are_lost_beyond_rc():
    """With bond states a coated pair that never touched does not attract; one that touched
    is bonded, held by the well while inside r_c s and free once it passed r_c s."""
    bonded = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5, pair_params=WELL,
                          bond_lifetime=float("inf"))
    paper = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5, pair_params=WELL)
    st = _pair_state(0.0, types=(1, 1))
    st.positions[1, 0] = st.positions[0, 0] + 1.05
    f, _ = contact_forces(st, bonded)
    assert np.all(f == 0.0)
    f, _ = contact_forces(st, paper)
    assert np.isclose(f[0, 0], 0.05 * 0.05)
    assert len(run(st, bonded, dt=0.02, n_steps=100).bonds()) == 0
    # touching, parting slowly: bonded, pulled back
    st.positions[1, 0] = st.positions[0, 0] + 0.99
    st.velocities[:] = [[-0.01, 0, 0], [0.01, 0, 0]]
    out = run(st, bonded, dt=0.02, n_steps=300)
    assert out.bonds().tolist() == [[0, 1]]
    d = out.positions[1, 0] - out.positions[0, 0]
    assert 1.0 < d < 1.1 and out.velocities[1, 0] < 0.01
    # parting fast: out of the well, no bond, no force
    st.velocities[:] = [[-0.05, 0, 0], [0.05, 0, 0]]
    out = run(st, bonded, dt=0.02, n_steps=400)
    assert out.positions[1, 0] - out.positions[0, 0] > 1.1
    assert len(out.bonds()) == 0
    v = out.velocities.copy()
    later = run(out, bonded, dt=0.02, n_steps=50)
    np.testing.assert_array_equal(later.velocities, v)


def test_stretched_bonds_break_at_rate_one_over_tau():
    """512 heavy coated pairs part slowly after touching: a stretched bond survives each
    step with probability 1 - dt / tau (a binomial count within 4 sigma)."""
    g = (np.arange(8) - 3.5) * 3.0
    centres = np.stack(np.meshgrid(g, g, g), axis=-1).reshape(-1, 3)
    half = np.array([0.4995, 0.0, 0.0])
    pos = np.concatenate([centres - half, centres + half])
    n = pos.shape[0]
    vel = np.zeros((n, 3))
    vel[: n // 2, 0] = -0.5e-4
    vel[n // 2:, 0] = 0.5e-4
    st = GranularState(Box(24.0, 24.0, 24.0), pos, np.ones(n), np.ones(n, np.int64),
                       density=1e6, velocities=vel)
    tau, dt, steps = 500.0, 1.0, 510
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5, pair_params=WELL, bond_lifetime=tau)
    first = run(st, model, dt=dt, n_steps=1, seed=3)
    assert len(first.bonds()) == n // 2
    out = run(first, model, dt=dt, n_steps=steps - 1, seed=3)
    sep = out.positions[n // 2:, 0] - out.positions[: n // 2, 0]
    assert np.all((sep > 1.04) & (sep < 1.1))
    # steps stretched: from the first with r >= s (0.999 + 1e-4 k >= 1) to the last
    stretched = steps - 10
    p = (1.0 - dt / tau) ** stretched
    k = len(out.bonds())
    sigma = np.sqrt(n // 2 * p * (1 - p))
    assert abs(k - n // 2 * p) < 4 * sigma, (k, n // 2 * p, sigma)
    # the draw depends on (seed, step, i, j) only: a run in two parts is the same
    half = run(run(first, model, dt=dt, n_steps=200, seed=3), model, dt=dt,
               n_steps=steps - 201, seed=3)
    assert half.bonds().tolist() == out.bonds().tolist()


def test_same_run_on_any_thread_count():
    """The pair loop's force chunks are fixed by the machine and N, not the threads."""
    import numba

    from gelgrain._config import num_threads

    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _model(**PARAMS)
    outs = []
    for k in sorted({1, min(2, numba.config.NUMBA_NUM_THREADS)}):
        with num_threads(k):
            outs.append(run(st, m, dt=0.02, n_steps=300, gravity=(0, 0, -0.02), floor=0.0))
    for o in outs[1:]:
        np.testing.assert_array_equal(o.positions, outs[0].positions)
        np.testing.assert_array_equal(o.omegas, outs[0].omegas)


@pytest.mark.parametrize("chunks", ["2", "3"])
def test_force_chunks_give_the_one_chunk_forces(monkeypatch, chunks):
    """A force chunk buffers the rows of the grains of other chunks it reaches (in cell order
    the next layer and the grains across the periodic faces): any chunk count gives the
    one-chunk forces and torques to rounding."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _model(**PARAMS)
    kw = dict(dt=0.02, gravity=(0, 0, -0.02), floor=0.0)
    st = run(st, m, n_steps=200, **kw)
    assert len(st.contacts()[0]) > 300
    monkeypatch.setenv("GELGRAIN_FORCE_CHUNKS", "1")
    f1, t1 = contact_forces(st, m, **kw)
    monkeypatch.setenv("GELGRAIN_FORCE_CHUNKS", chunks)
    fc, tc = contact_forces(st, m, **kw)
    assert _rel(fc, f1) < 1e-12
    assert _rel(tc, t1) < 1e-12


def test_grain_order_does_not_show():
    """The engine renumbers the grains in cell order: a state given in another order runs to
    the same grains (to rounding), its contacts listed by its own indices (i < j) with the
    same shear."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _model(**PARAMS)
    kw = dict(dt=0.02, gravity=(0, 0, -0.02), floor=0.0)
    perm = np.random.default_rng(1).permutation(st.n)
    other = GranularState(st.box, st.positions[perm], st.diameters[perm], st.typeid[perm],
                          st.types, st.density, st.velocities[perm], st.omegas[perm],
                          st.images[perm])
    a = run(st, m, n_steps=150, **kw)
    b = run(other, m, n_steps=150, **kw)
    assert a.list_builds >= 2
    np.testing.assert_allclose(b.positions, a.positions[perm], rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.omegas, a.omegas[perm], rtol=0, atol=1e-12)
    pa, sa = a.contacts()
    pb, sb = b.contacts()
    assert len(pa) > 300 and np.all(pb[:, 0] < pb[:, 1])
    # b's pairs in a's indices: the same pairs, the shear of (i, j) odd in the order
    ia, ja = perm[pb[:, 0]], perm[pb[:, 1]]
    sign = np.where(ia < ja, 1.0, -1.0)[:, None]
    key = np.stack([np.minimum(ia, ja), np.maximum(ia, ja)], axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    np.testing.assert_array_equal(key[order], pa)
    np.testing.assert_allclose((sb * sign)[order], sa, rtol=0, atol=1e-12)


def test_plate_above_matches_lammps_zplane_hi(tmp_path):
    """A second wall, facing down, over grains pressed against it: as LAMMPS's ``zplane lo
    hi`` (forces of one step to 1e-12, 300 steps to 1e-8)."""
    st = _lattice_state(200, 5.0, 0.98, seed=9, z0=0.5, vel=0.05)
    top = float(np.median(np.sort(st.positions[:, 2])[-25:])) + 0.47
    lid = [Wall((0.0, 0.0, top), (0.0, 0.0, -1.0))]
    m = _model(**PARAMS)
    for steps, tol in ((1, 1e-12), (300, 1e-8)):
        out = run(st, m, dt=0.02, n_steps=steps, gravity=(0, 0, -0.01), floor=0.0, walls=lid)
        ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=steps, g=0.01, floor=0.0,
                          ceiling=top)
        touching = out._engine["wtouch"].reshape(st.n, 2)
        assert np.count_nonzero(touching[:, 1]) > 10
        assert _rel(out.forces, ref["f"]) < tol
        assert _rel(out.torques, ref["torque"]) < tol
        assert _rel(out.unwrapped_positions(), ref["x"]) < tol
        assert _rel(out.omegas, ref["omega"]) < tol


def test_sphere_rolls_down_a_tilted_wall():
    """A plane through the origin tilted by theta (normal (sin, 0, cos)), vertical gravity:
    the ball rolls downhill along (cos, 0, -sin) at a = 5/7 g sin theta, as on the tilted
    floor, and keeps its distance R - delta from the plane."""
    theta = np.arctan(0.3)
    nrm = np.array([np.sin(theta), 0.0, np.cos(theta)])
    down = np.array([np.cos(theta), 0.0, -np.sin(theta)])
    g0 = 1e-3
    m = np.pi / 6.0
    delta = m * g0 * np.cos(theta)
    st = GranularState(Box(10.0, 10.0, 10.0), [(0.5 - delta) * nrm], [1.0], [0])
    model = HookeHistory(kn=1.0, restitution=0.3, mu=0.2)
    plane = [Wall((0.0, 0.0, 0.0), tuple(nrm))]
    xs = []
    for _ in range(40):
        st = run(st, model, dt=0.02, n_steps=100, gravity=(0, 0, -g0), walls=plane)
        xs.append(st.unwrapped_positions()[0] @ down)
    assert np.isclose(st.unwrapped_positions()[0] @ nrm, 0.5 - delta, rtol=1e-6)
    t = 2.0 * np.arange(1, 41)
    sel = t > 40
    a = 2.0 * np.polyfit(t[sel], np.array(xs)[sel], 2)[0]
    assert np.isclose(a, 5.0 / 7.0 * g0 * np.sin(theta), rtol=1e-9)


def test_moving_plate_squeezes_a_grain():
    """A plate coming down at v onto a grain resting on the floor (no gravity, damped):
    quasi-statically the two overlaps are equal and sum to the plate's advance, so the plate
    pushes with k_n (v t - gap) / 2; the plate passed on continues where it stopped."""
    st = GranularState(Box(6.0, 6.0, 10.0), [[0.0, 0.0, 0.5]], [1.0], [0])
    model = HookeHistory(kn=1.0, restitution=0.1, mu=0.5)
    v = 1e-3
    plate = [Wall((0.0, 0.0, 1.01), (0.0, 0.0, -1.0), (0.0, 0.0, -v))]
    out = run(st, model, dt=0.02, n_steps=2000, floor=0.0, walls=plate)
    gap_t = 0.01 / v
    t = 2000 * 0.02
    assert np.isclose(out.walls[0].point[2], 1.01 - v * t, rtol=1e-12)
    squeeze = v * (t - gap_t)
    z = out.positions[0, 2]
    assert np.isclose(0.5 - z, squeeze / 2, rtol=1e-6)
    both = run(run(st, model, dt=0.02, n_steps=1200, floor=0.0, walls=plate), model,
               dt=0.02, n_steps=800, floor=0.0, walls=())
    assert both.walls == ()
    part = run(st, model, dt=0.02, n_steps=1200, floor=0.0, walls=plate)
    rest = run(part, model, dt=0.02, n_steps=800, floor=0.0, walls=part.walls)
    np.testing.assert_array_equal(rest.positions, out.positions)
    assert rest.walls == out.walls


def test_per_pair_table_matches_naive_contact_law():
    """Three pairs of types with their own k_n, k_t, gamma_n, gamma_t and mu (the pair loop
    groups each block of contacts by pair of types): the setup pass's forces and torques
    (history zero, so a contact past the Coulomb bound has no tangential force, as LAMMPS)
    agree with an all-pairs NumPy evaluation of the law to rounding."""
    st = _lattice_state(600, 6.0, 0.97, seed=5, z0=0.45)
    over = {("uncoated", "coated"): {"kn": 1.5, "mu": 0.1, "gamma_n": 0.2},
            ("coated", "coated"): {"kn": 0.8, "kt": 0.3, "gamma_t": 0.4, "mu": 0.6}}
    model = HookeHistory(kn=1.0, gamma_n=0.5, mu=0.3, pair_params=over)
    f, tq = contact_forces(st, model, dt=0.01)

    def law(a, b):
        p = {"kn": 1.0, "gamma_n": 0.5, "mu": 0.3, "kt": None, "gamma_t": None}
        p.update(over.get((st.types[a], st.types[b]), over.get((st.types[b], st.types[a]), {})))
        kt = 2.0 / 7.0 * p["kn"] if p["kt"] is None else p["kt"]
        gt = 0.5 * p["gamma_n"] if p["gamma_t"] is None else p["gamma_t"]
        return p["kn"], kt, p["gamma_n"], gt, p["mu"]

    x, v, w, rad, m = st.positions, st.velocities, st.omegas, 0.5 * st.diameters, st.masses
    lengths = np.diag(st.box.to_matrix())
    fr = np.zeros_like(f)
    tr = np.zeros_like(tq)
    slipped = held = 0
    for i in range(st.n):
        d = x[i] - x[i + 1:]
        d -= lengths * np.round(d / lengths)
        r = np.linalg.norm(d, axis=1)
        for k in np.nonzero(r < rad[i] + rad[i + 1:])[0]:
            j = i + 1 + k
            kn, _, gn, gt, mu = law(st.typeid[i], st.typeid[j])
            de, rr = d[k], r[k]
            vr = v[i] - v[j]
            vt = vr - de * (vr @ de) / rr**2
            vtr = vt + np.cross(de, (rad[i] * w[i] + rad[j] * w[j]) / rr)
            meff = m[i] * m[j] / (m[i] + m[j])
            ccel = kn * (rad[i] + rad[j] - rr) / rr - meff * gn * (vr @ de) / rr**2
            ft = -meff * gt * vtr
            if np.linalg.norm(ft) > mu * abs(ccel * rr):
                ft[:] = 0.0
                slipped += 1
            else:
                held += 1
            fr[i] += ccel * de + ft
            fr[j] -= ccel * de + ft
            tor = np.cross(de, ft) / rr
            tr[i] -= rad[i] * tor
            tr[j] -= rad[j] * tor
    assert slipped > 20 and held > 20
    assert _rel(f, fr) < 1e-12
    assert _rel(tq, tr) < 1e-12


def _hertz_model(floor_tangential="lammps_contact_radius"):
    # k_n [energy / length^3]: 20 gives overlaps of a few percent under the pour's gravity
    return HookeHistory(kn=20.0, kt=20.0 * 2.0 / 7.0, gamma_n=0.5, gamma_t=0.25, mu=0.3,
                        floor_tangential=floor_tangential, normal="hertz")


def test_hertz_forces_of_one_configuration_match_lammps(tmp_path):
    """gran/hertz/history and fix wall/gran hertz/history: the setup pass and one step (the
    history enters), forces and torques to rounding."""
    st = _lattice_state(300, 6.0, 0.97, seed=1, z0=0.45)
    m = _hertz_model()
    cmds = input_commands(m, st, tmp_path / "x.data", dt=0.01, n_steps=0, gravity=0.01,
                          floor=0.0)
    assert "pair_style gran/hertz/history" in " ".join(cmds)
    assert "wall/gran hertz/history" in " ".join(cmds)
    f, tq = contact_forces(st, m, dt=0.01, gravity=(0, 0, -0.01), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.01, n_steps=0, g=0.01, floor=0.0)
    assert np.count_nonzero(np.any(tq != 0, axis=1)) > 100
    # not the Hooke forces: the contact radius enters
    fh, _ = contact_forces(st, _model(20.0, 20.0 * 2.0 / 7.0, 0.5, 0.25, 0.3), dt=0.01,
                           gravity=(0, 0, -0.01), floor=0.0)
    assert _rel(fh, ref["f"]) > 0.1
    assert _rel(f, ref["f"]) < 1e-12
    assert _rel(tq, ref["torque"]) < 1e-12
    one = run(st, m, dt=0.01, n_steps=1, gravity=(0, 0, -0.01), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.01, n_steps=1, g=0.01, floor=0.0)
    assert _rel(one.forces, ref["f"]) < 1e-12
    assert _rel(one.torques, ref["torque"]) < 1e-12
    assert _rel(one.omegas, ref["omega"]) < 1e-12


def test_hertz_pour_trajectory_matches_lammps(tmp_path):
    """300 grains poured onto the floor with the Hertz normal, 500 steps (contacts slide and
    end, the list is rebuilt): positions, velocities and spins as LAMMPS's."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = _hertz_model()
    out = run(st, m, dt=0.01, n_steps=500, gravity=(0, 0, -0.02), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.01, n_steps=500, g=0.02, floor=0.0)
    assert out.list_builds >= 5
    assert np.count_nonzero(out._engine["wtouch"]) > 20
    assert len(out.contacts()[0]) > 300
    assert _rel(out.unwrapped_positions(), ref["x"]) < 1e-8
    assert _rel(out.velocities, ref["v"]) < 1e-8
    assert _rel(out.omegas, ref["omega"]) < 1e-8


def _hertz_collision(v0, dt):
    """An undamped head-on Hertz collision of two unit grains at relative speed v0: (contact
    time, the largest overlap, rebound speed / v0), the contact's ends interpolated between
    steps."""
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5, normal="hertz")
    gap = 0.01
    st = GranularState(Box(12.0, 12.0, 12.0), [[-0.5 - gap, 0.0, 0.0], [0.5 + gap, 0.0, 0.0]],
                       [1.0, 1.0], [0, 0], velocities=[[0.5 * v0, 0, 0], [-0.5 * v0, 0, 0]])
    overlap = [1.0 - (st.positions[1, 0] - st.positions[0, 0])]
    while True:
        st = run(st, model, dt=dt, n_steps=1)
        overlap.append(1.0 - (st.positions[1, 0] - st.positions[0, 0]))
        if overlap[-2] > 0.0 >= overlap[-1]:
            break
    o = np.array(overlap)
    inside = np.nonzero(o > 0)[0]
    a, b = inside[0], inside[-1]
    t_in = (a - 1) + o[a - 1] / (o[a - 1] - o[a])
    t_out = b + o[b] / (o[b] - o[b + 1])
    return (t_out - t_in) * dt, o.max(), (st.velocities[1, 0] - st.velocities[0, 0]) / v0


def test_hertz_head_on_collision_time_and_overlap():
    """Undamped Hertz: delta_max = (5 m_eff v^2 / (4 k_n sqrt(R_eff)))^(2/5) and t_c = 2.9432
    delta_max / v (energy balance; Johnson, Contact Mechanics, sec. 11.4), so doubling the
    impact speed shortens the contact by 2^(1/5); the rebound speed is the impact speed.
    dt = t_c / 900: the integrator's error is far below the tolerances."""
    meff = np.pi / 12.0
    dt = 0.004
    times = []
    for v0 in (0.1, 0.2):
        tc, dmax, e = _hertz_collision(v0, dt)
        want = (1.25 * meff * v0 * v0 / (1.0 * np.sqrt(0.25))) ** 0.4
        assert abs(dmax / want - 1.0) < 1e-5
        assert abs(tc / hertz_contact_time(1.0, meff, 0.25, v0) - 1.0) < 1e-5
        assert abs(e - 1.0) < 1e-6  # elastic: the relative velocity reversed, undiminished
        times.append(tc)
    assert abs(times[0] / times[1] / 2.0 ** 0.2 - 1.0) < 1e-5


def test_hertz_time_step_checked_against_hertz_contact_time():
    """The check uses hertz_contact_time at twice the fastest grain's speed (no gravity,
    no walls here); restitution and an unknown normal are refused."""
    st = _pair_state(0.1)
    model = HookeHistory(kn=1.0, gamma_n=0.1, normal="hertz")
    tc = hertz_contact_time(1.0, st.masses[0] / 2, 0.25, 0.1)
    run(st, model, dt=0.099 * tc, n_steps=1)
    with pytest.raises(TimeStepError, match="t_c / 10"):
        run(st, model, dt=0.101 * tc, n_steps=1)
    with pytest.raises(ValueError, match="restitution"):
        HookeHistory(restitution=0.5, normal="hertz")
    with pytest.raises(ValueError, match="floor_params"):
        HookeHistory(gamma_n=0.1, floor_params={"restitution": 0.5}, normal="hertz")
    with pytest.raises(ValueError, match="normal"):
        HookeHistory(normal="jkr")


@pytest.mark.parametrize("floor_tangential", ["hooke", "lammps_contact_radius"])
def test_hertz_grain_rests_at_the_hertz_overlap(floor_tangential):
    """A damped grain settles on the floor where k_n sqrt(R delta) delta = m g: delta =
    (m g / (k_n sqrt(R)))^(2/3) (both floor semantics share the normal force)."""
    g0 = 1e-3
    model = HookeHistory(kn=1.0, gamma_n=5.0, mu=0.5, normal="hertz",
                         floor_tangential=floor_tangential)
    r = 0.5
    m = np.pi / 6.0
    st = GranularState(Box(10.0, 10.0, 10.0), [[0.0, 0.0, r]], [2 * r], [0])
    out = run(st, model, dt=0.05, n_steps=4000, gravity=(0, 0, -g0), floor=0.0)
    want = (m * g0 / np.sqrt(r)) ** (2.0 / 3.0)
    assert abs((r - out.positions[0, 2]) / want - 1.0) < 1e-9
    assert abs(out.velocities[0, 2]) < 1e-12
