"""Rolling and twisting resistance, the coated pairs' well and rotating plates of the granular
engine: agreement with LAMMPS ``pair granular`` (and ``hybrid/overlay ... lepton/sphere`` for
the well), analytic checks of twisting and of the plates' surface velocity."""

import numpy as np
import pytest

from gelgrain import Box
from gelgrain.granular import (
    GranularState,
    HookeHistory,
    Wall,
    contact_forces,
    potential_energy,
    run,
)
from gelgrain.io.lammps_granular import input_commands

from .test_granular import _cluster, _lammps_run, _lattice_state, _rel

# pair granular: hooke, mass_velocity damping, linear_history tangential, lever arm at the
# contact point
BASE = dict(kn=1.0, kt=2.0 / 7.0, gamma_n=0.5, gamma_t=0.25, mu=0.3, contact_torque=True,
            tangential="linear_history")
SDS = dict(k_roll=0.5, gamma_roll=0.3, mu_roll=0.1, k_twist=0.2, gamma_twist=0.1,
           mu_twist=0.05)


def _granular_model(twisting):
    if twisting == "sds":
        return HookeHistory(**BASE, **SDS)
    return HookeHistory(**BASE, k_roll=0.5, gamma_roll=0.3, mu_roll=0.1, twisting="marshall")


@pytest.mark.parametrize("twisting", ["sds", "marshall"])
def test_rolling_and_twisting_forces_match_lammps_pair_granular(tmp_path, twisting):
    """pair granular ... rolling sds ... twisting sds / marshall, fix wall/gran granular for
    the floor: the setup pass (the dashpots, the caps) and one step (the histories enter)."""
    st = _lattice_state(300, 6.0, 0.97, seed=1, z0=0.45)
    m = _granular_model(twisting)
    cmds = " ".join(input_commands(m, st, tmp_path / "x.data", dt=0.02, n_steps=0,
                                   gravity=0.01, floor=0.0))
    assert "pair_style granular" in cmds and "wall/gran granular" in cmds
    assert f"twisting {twisting}" in cmds and "rolling sds" in cmds
    kw = dict(gravity=(0, 0, -0.01), floor=0.0)
    f, tq = contact_forces(st, m, dt=0.02, **kw)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=0, g=0.01, floor=0.0)
    # the rolling and twisting torques are a sizeable part of the torques
    _, tq0 = contact_forces(st, HookeHistory(**BASE), dt=0.02, **kw)
    assert _rel(tq0, ref["torque"]) > 0.05
    assert _rel(f, ref["f"]) < 1e-12
    assert _rel(tq, ref["torque"]) < 1e-12
    one = run(st, m, dt=0.02, n_steps=1, **kw)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=1, g=0.01, floor=0.0)
    assert np.count_nonzero(one._engine["hist"][:, 6]) > 100
    assert _rel(one.forces, ref["f"]) < 1e-12
    assert _rel(one.torques, ref["torque"]) < 1e-12
    assert _rel(one.omegas, ref["omega"]) < 1e-12


@pytest.mark.parametrize("twisting", ["sds", "marshall"])
def test_rolling_and_twisting_pour_matches_lammps_pair_granular(tmp_path, twisting):
    """300 grains poured onto the floor with rolling and twisting resistance, 500 steps
    (contacts turn, slip and end; the list is rebuilt): as LAMMPS pair granular. The box is
    wider than the heap: LAMMPS 22 Jul 2025 (newton off) negates every history value of a
    contact that becomes a periodic one at a list rebuild on its second grain's side (fix
    neigh/history), right for the tangential displacement, not for the rolling
    displacement and the twist angle, which are even under i <-> j."""
    lat = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    st = GranularState(Box(12.0, 12.0, lat.box.to_matrix()[2, 2]), lat.positions,
                       lat.diameters, lat.typeid, density=lat.density,
                       velocities=lat.velocities, omegas=lat.omegas)
    m = _granular_model(twisting)
    out = run(st, m, dt=0.02, n_steps=500, gravity=(0, 0, -0.02), floor=0.0)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=500, g=0.02, floor=0.0)
    assert out.list_builds >= 5
    on = (out._engine["touch"] & 1) != 0
    assert np.count_nonzero(out._engine["hist"][on, 6]) > 50
    assert np.count_nonzero(out._engine["whist"][:, 6]) > 20
    assert np.abs(out.positions[:, :2]).max() < 5.5  # no contact across the box faces
    assert _rel(out.unwrapped_positions(), ref["x"]) < 1e-8
    assert _rel(out.velocities, ref["v"]) < 1e-8
    assert _rel(out.omegas, ref["omega"]) < 1e-8


def test_linear_history_differs_from_classic_as_contacts_turn(tmp_path):
    """The two frames of the tangential history (pair granular's linear_history keeps its
    length as the contact turns, gran/hooke/history's is projected): the same first step,
    then apart; each matches its LAMMPS style (the pour tests above and in test_granular)."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    kw = dict(dt=0.02, gravity=(0, 0, -0.02), floor=0.0)
    new = HookeHistory(**BASE)
    old = HookeHistory(**{**BASE, "tangential": "classic"})
    a, b = run(st, new, n_steps=1, **kw), run(st, old, n_steps=1, **kw)
    assert _rel(a.forces, b.forces) < 1e-12
    a, b = run(st, new, n_steps=300, **kw), run(st, old, n_steps=300, **kw)
    assert _rel(a.velocities, b.velocities) > 1e-6


def _spinning_ball(model, w0, g0=1e-3):
    """A ball resting on the floor at its equilibrium overlap, spinning at w0 about z."""
    r = 0.5
    m = np.pi / 6.0
    delta = m * g0 / model.kn
    return GranularState(Box(10.0, 10.0, 10.0), [[0.0, 0.0, r - delta]], [2 * r], [0],
                         omegas=[[0.0, 0.0, w0]])


def test_twisting_slip_stops_a_spinning_ball_at_constant_rate():
    """A ball spinning about the contact normal on the floor: a stiff twist spring slips at
    once, the torque is mu_twist m g, so w falls linearly at mu_twist m g / I (I = 2/5 m R^2;
    from half a step in: the setup pass has no twist yet) and the ball stops (then held by
    the spring); nothing else moves."""
    g0, w0, mut = 1e-3, 0.05, 0.02
    model = HookeHistory(kn=1.0, restitution=0.3, mu=0.5, k_twist=10.0, gamma_twist=0.0,
                         mu_twist=mut)
    st = _spinning_ball(model, w0, g0)
    m = st.masses[0]
    rate = mut * m * g0 / (0.4 * m * 0.25)
    ws = []
    for _ in range(10):
        st = run(st, model, dt=0.02, n_steps=20, gravity=(0, 0, -g0), floor=0.0)
        ws.append(st.omegas[0, 2])
    t = 0.4 * np.arange(1, 11)
    np.testing.assert_allclose(ws, w0 - rate * (t - 0.01), rtol=0, atol=1e-12 * w0)
    assert np.all(st.omegas[0, :2] == 0.0) and np.all(st.velocities[0, :2] == 0.0)
    stop = w0 / rate
    st = run(st, model, dt=0.02, n_steps=round(1.5 * stop / 0.02), gravity=(0, 0, -g0),
             floor=0.0)
    assert abs(st.omegas[0, 2]) < 1e-3 * w0


def test_twisting_dashpot_and_spring_follow_the_torsional_oscillator():
    """Below the cap: I dw/dt = -k theta - gamma w. The dashpot alone (k = 0) slows the spin
    as exp(-gamma t / I); the spring alone makes theta oscillate as (w0 / W) sin W t, W =
    sqrt(k / I) (the integrator's error: first order in the dashpot, whose rate lags half a
    step, second order in the spring)."""
    g0, w0 = 1e-3, 0.01
    inertia = 0.4 * np.pi / 6.0 * 0.25
    gamma = 0.002
    model = HookeHistory(kn=1.0, restitution=0.3, mu=0.5, gamma_twist=gamma, mu_twist=10.0)
    st = _spinning_ball(model, w0, g0)
    dt = 0.02
    out = run(st, model, dt=dt, n_steps=5000, gravity=(0, 0, -g0), floor=0.0)
    rate = np.log(out.omegas[0, 2] / w0) / (5000 * dt)
    assert abs(rate / (-gamma / inertia) - 1.0) < gamma * dt / inertia
    k = 1e-3
    model = HookeHistory(kn=1.0, restitution=0.3, mu=0.5, k_twist=k, mu_twist=10.0)
    big = np.sqrt(k / inertia)
    st = _spinning_ball(model, w0, g0)
    errs = []
    for dt in (0.04, 0.02):
        s, err = st, 0.0
        steps = round(0.5 / dt)
        for c in range(1, 41):
            s = run(s, model, dt=dt, n_steps=steps, gravity=(0, 0, -g0), floor=0.0)
            t = c * steps * dt
            theta = s._engine["whist"][0, 6]
            err = max(err, abs(theta - w0 / big * np.sin(big * t)))
        errs.append(err)
        assert err < 1e-4 * w0 / big
    assert 3.0 < errs[0] / errs[1] < 5.0


def test_twist_energy_is_stored_in_the_spring():
    """Undamped twisting below the cap conserves spin energy plus k_twist theta^2 / 2."""
    g0, w0 = 1e-3, 0.01
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5, k_twist=1e-3, mu_twist=10.0)
    st = _spinning_ball(model, w0, g0)
    inertia = 0.4 * st.masses[0] * 0.25
    e0 = 0.5 * inertia * w0**2
    es = []
    for _ in range(20):
        st = run(st, model, dt=0.02, n_steps=50, gravity=(0, 0, -g0), floor=0.0)
        theta = st._engine["whist"][0, 6]
        es.append(0.5 * inertia * st.omegas[0, 2] ** 2 + 0.5 * 1e-3 * theta**2)
        assert np.isclose(potential_energy(st, model, (0, 0, -g0), floor=0.0)
                          - potential_energy(st, HookeHistory(kn=1.0, gamma_n=0.0, mu=0.5),
                                             (0, 0, -g0), floor=0.0), 0.5 * 1e-3 * theta**2,
                          rtol=1e-12, atol=1e-30)
    assert np.ptp(es) < 1e-3 * e0


WELL = {("coated", "coated"): {"k_att": 0.05, "r_c": 1.1}}


def test_coated_well_pour_matches_lammps_hybrid_overlay(tmp_path):
    """The coated pairs' well is LAMMPS hybrid/overlay gran/hooke/history + lepton/sphere
    (0.5 k_att (r - s)^2 for s <= r < r_c s): forces of one configuration to rounding, a
    500-step pour of 300 grains (half coated, two sizes) to 1e-8."""
    st = _lattice_state(300, 6.0, 1.02, seed=2, z0=0.6)
    m = HookeHistory(kn=1.0, kt=2.0 / 7.0, gamma_n=0.5, gamma_t=0.25, mu=0.3,
                     floor_tangential="lammps_contact_radius", pair_params=WELL)
    cmds = input_commands(m, st, tmp_path / "x.data", dt=0.02, n_steps=0, floor=0.0)
    assert any(c.startswith("pair_style hybrid/overlay gran/hooke/history") for c in cmds)
    kw = dict(gravity=(0, 0, -0.02), floor=0.0)
    f, tq = contact_forces(st, m, dt=0.02, **kw)
    f0, _ = contact_forces(st, HookeHistory(**{k: getattr(m, k) for k in (
        "kn", "kt", "gamma_n", "gamma_t", "mu", "floor_tangential")}), dt=0.02, **kw)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=0, g=0.02, floor=0.0)
    assert _rel(f0, ref["f"]) > 1e-3  # the well is felt
    assert _rel(f, ref["f"]) < 1e-12
    assert _rel(tq, ref["torque"]) < 1e-12
    out = run(st, m, dt=0.02, n_steps=500, **kw)
    ref = _lammps_run(tmp_path, st, m, dt=0.02, n_steps=500, g=0.02, floor=0.0)
    assert _rel(out.unwrapped_positions(), ref["x"]) < 1e-8
    assert _rel(out.velocities, ref["v"]) < 1e-8
    assert _rel(out.omegas, ref["omega"]) < 1e-8


def test_coated_well_matches_naive_all_pairs_reference():
    """Frictionless, undamped grains at rest: the forces are the Hooke repulsion of touching
    pairs plus, between coated grains, -k_att (r - s) for s <= r < r_c s, summed over all
    pairs by NumPy."""
    model = HookeHistory(kn=1.0, gamma_n=0.0, mu=0.0, pair_params=WELL)
    rng = np.random.default_rng(8)
    st = _cluster(seed=8, vel=0.0, omega=0.0)
    st.positions = st.positions * 1.07 + rng.normal(0, 0.03, st.positions.shape)
    st.typeid[:] = (rng.random(st.n) < 0.7).astype(np.int64)
    f, tq = contact_forces(st, model)
    ref = np.zeros_like(f)
    wells = 0
    for i in range(st.n):
        for j in range(st.n):
            if i == j:
                continue
            d = st.positions[i] - st.positions[j]
            r = np.linalg.norm(d)
            s = 0.5 * (st.diameters[i] + st.diameters[j])
            if r < s:
                ref[i] += (s - r) * d / r
            elif st.typeid[i] == 1 and st.typeid[j] == 1 and r < 1.1 * s:
                ref[i] -= 0.05 * (r - s) * d / r
                wells += 1
    assert wells > 40
    assert _rel(f, ref) < 1e-12
    assert np.all(tq == 0.0)


def _far_grain():
    return GranularState(Box(20.0, 20.0, 20.0), [[5.0, 5.0, 5.0]], [1.0], [0])


def test_rotating_plate_normal_and_axis_follow_the_rigid_motion():
    """A plate turning at Omega about an axis through c, c moving at v: after time t its
    normal is the start normal turned by |Omega| t about Omega (Rodrigues), its point is c(t)
    plus the turned offset, c(t) = c + v t."""
    om = np.array([0.3, -0.5, 0.2]) * 0.02
    v = np.array([1e-3, 0.0, -2e-3])
    c0 = np.array([0.5, -1.0, 0.0])
    p0 = np.array([0.5, -1.0, 1.0])
    n0 = np.array([1.0, 2.0, 2.0]) / 3.0
    plate = Wall(tuple(p0), tuple(n0), tuple(v), tuple(om), tuple(c0))
    model = HookeHistory(kn=1.0, restitution=0.5)
    dt, steps = 0.02, 3000
    out = run(_far_grain(), model, dt=dt, n_steps=steps, walls=[plate])
    t = dt * steps
    k = om / np.linalg.norm(om)
    ang = np.linalg.norm(om) * t

    def turn(u):
        return (u * np.cos(ang) + np.cross(k, u) * np.sin(ang)
                + k * (k @ u) * (1.0 - np.cos(ang)))

    w = out.walls[0]
    assert ang > 0.5
    np.testing.assert_allclose(w.normal, turn(n0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(w.axis_point, c0 + v * t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(w.point, c0 + v * t + turn(p0 - c0), rtol=0, atol=1e-12)
    assert w.angular_velocity == tuple(om) and w.velocity == tuple(v)


def test_turntable_drags_a_resting_grain_with_its_surface_velocity():
    """A grain at rest on a horizontal plate spinning about the vertical axis through c: the
    plate's surface moves at Omega x (x_c - c) under the grain, so the tangential dashpot
    force is m gamma_t Omega x (x_c - c) (setup pass), the same as on a plate translating at
    that velocity, and zero on a plate at rest."""
    g0 = 1e-3
    m = np.pi / 6.0
    delta = m * g0
    model = HookeHistory(kn=1.0, gamma_n=0.3, gamma_t=0.2, mu=0.8)
    pos = np.array([1.2, -0.7, 0.5 - delta])
    st = GranularState(Box(10.0, 10.0, 10.0), [pos], [1.0], [0])
    c = np.array([0.1, 0.3, 0.0])
    om = np.array([0.0, 0.0, 0.001])
    spin = Wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), angular_velocity=tuple(om), axis_point=tuple(c))
    foot = pos - (pos[2]) * np.array([0.0, 0.0, 1.0])
    surface = np.cross(om, foot - c)
    kw = dict(gravity=(0, 0, -g0))
    f, tq = contact_forces(st, model, dt=0.02, walls=[spin], **kw)
    ft = m * 0.2 * surface
    np.testing.assert_allclose(f[0, :2], ft[:2], rtol=1e-12, atol=0)
    assert abs(f[0, 2] - (delta - m * g0)) < 1e-15
    # tau = -R n x F_t
    np.testing.assert_allclose(tq[0], -0.5 * np.cross([0.0, 0.0, 1.0], ft), rtol=1e-12, atol=0)
    fv, tv = contact_forces(st, model, dt=0.02, walls=[Wall((0.0, 0.0, 0.0), (0.0, 0.0, 1.0),
                                                           tuple(surface))], **kw)
    np.testing.assert_allclose(fv, f, rtol=1e-14, atol=1e-18)
    np.testing.assert_allclose(tv, tq, rtol=1e-14, atol=1e-18)
    f0, _ = contact_forces(st, model, dt=0.02, walls=[Wall((0.0, 0.0, 0.0))], **kw)
    assert np.all(f0[0, :2] == 0.0)


def test_tilting_side_plate_pushes_with_its_surface_velocity():
    """A vertical side plate tilting about its bottom edge (axis along y at x = 0, z = 0):
    its surface at height h moves along its normal at Omega h, so a grain resting against it
    at height h feels the normal dashpot m gamma_n Omega h on top of the spring, growing with
    h, and no tangential force."""
    gn = 0.3
    model = HookeHistory(kn=1.0, gamma_n=gn, mu=0.5)
    rate = 0.002
    plate = Wall((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), angular_velocity=(0.0, rate, 0.0))
    m = np.pi / 6.0
    for h in (0.5, 1.5, 3.0):
        st = GranularState(Box(10.0, 10.0, 10.0), [[0.49, 0.0, h]], [1.0], [0])
        f, tq = contact_forces(st, model, dt=0.02, walls=[plate])
        # Omega x (x_c - c) = (0, w, 0) x (0, 0, h) = (w h, 0, 0): towards the grain
        np.testing.assert_allclose(f[0], [0.01 + m * gn * rate * h, 0.0, 0.0], rtol=1e-12,
                                   atol=1e-18)
        assert np.all(tq == 0.0)


def test_tilting_plate_runs_in_parts_equal_one_run():
    """Grains on the floor pushed by a side plate tilting about its bottom edge: a run in
    two parts (the second given the first's ``walls``) is the one run bit for bit, and the
    plate stands where the analytic rotation puts it."""
    st = _lattice_state(60, 5.0, 1.02, seed=3, z0=0.55, vel=0.01, omega=0.0, types=1)
    model = HookeHistory(kn=1.0, restitution=0.5, mu=0.5, k_roll=0.2, gamma_roll=0.1,
                         mu_roll=0.1, k_twist=0.1, gamma_twist=0.05, mu_twist=0.05)
    rate = 0.004
    plate = Wall((-2.45, 0.0, 0.0), (1.0, 0.0, 0.0), angular_velocity=(0.0, rate, 0.0))
    kw = dict(dt=0.02, gravity=(0, 0, -0.01), floor=0.0)
    one = run(st, model, n_steps=400, walls=[plate], **kw)
    part = run(st, model, n_steps=170, walls=[plate], **kw)
    two = run(part, model, n_steps=230, walls=part.walls, **kw)
    for name in ("positions", "velocities", "omegas", "forces", "torques"):
        np.testing.assert_array_equal(getattr(two, name), getattr(one, name))
    assert two.walls == one.walls
    ang = rate * 400 * 0.02
    np.testing.assert_allclose(one.walls[0].normal, [np.cos(ang), 0.0, -np.sin(ang)],
                               rtol=0, atol=1e-13)
    # the plate leaned into the grains and pushed some
    touching = one._engine["wtouch"].reshape(st.n, 2)[:, 1]
    assert np.count_nonzero(touching) > 3


def test_bad_twisting_and_wall_input_is_refused():
    with pytest.raises(ValueError, match="twisting"):
        HookeHistory(twisting="x")
    with pytest.raises(ValueError, match="tangential"):
        HookeHistory(tangential="x")
    with pytest.raises(ValueError, match="k_twist"):
        HookeHistory(k_twist=-1.0)
    with pytest.raises(ValueError, match="angular_velocity"):
        Wall(angular_velocity=(0.0, 1.0))
    st = _lattice_state(20, 5.0, 1.02, seed=3)
    for model, match in [(HookeHistory(k_twist=1.0), "k_twist"),
                         (HookeHistory(tangential="linear_history"), "contact_torque"),
                         (HookeHistory(**BASE, bond_lifetime=10.0, pair_params=WELL),
                          "bond_lifetime")]:
        with pytest.raises(ValueError, match=match):
            input_commands(model, st, "x.data", dt=0.01, n_steps=1)


def test_turning_plate_and_twist_history_survive_a_checkpoint(tmp_path):
    """A run stopped, written to GSD and read back goes on bit for bit with its turning plate
    and twist angles; a checkpoint written before the twist column existed (6 history
    values) reads with a zero twist angle."""
    from gelgrain.io.granular_gsd import read_granular_state, write_granular_state

    st = _lattice_state(60, 5.0, 1.02, seed=3, z0=0.55, vel=0.01, omega=0.05, types=1)
    model = HookeHistory(kn=1.0, restitution=0.5, mu=0.5, k_twist=0.1, gamma_twist=0.05,
                         mu_twist=0.05)
    plate = Wall((-2.45, 0.0, 0.0), (1.0, 0.0, 0.0), angular_velocity=(0.0, 0.004, 0.0))
    kw = dict(dt=0.02, gravity=(0, 0, -0.01), floor=0.0)
    one = run(st, model, n_steps=300, walls=[plate], **kw)
    part = run(st, model, n_steps=120, walls=[plate], **kw)
    assert np.count_nonzero(part._engine["hist"][:, 6]) > 10
    back = read_granular_state(write_granular_state(tmp_path / "c.gsd", part))
    assert back.walls == part.walls
    two = run(back, model, n_steps=180, walls=back.walls, **kw)
    np.testing.assert_array_equal(two.positions, one.positions)
    np.testing.assert_array_equal(two.omegas, one.omegas)
    assert two.walls == one.walls
    plain, arrays = part.checkpoint_data()
    arrays = {**arrays, "engine.hist": arrays["engine.hist"][:, :6],
              "engine.whist": arrays["engine.whist"][:, :6]}
    old = GranularState.from_checkpoint_data(plain, arrays)
    assert old._engine["hist"].shape[1] == 7 and np.all(old._engine["hist"][:, 6] == 0.0)
    np.testing.assert_array_equal(old._engine["hist"][:, :6], part._engine["hist"][:, :6])
