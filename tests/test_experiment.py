"""``gelgrain experiment``: the configuration file, the thresholds computed from rows, and the
command end to end at a tiny size (every file with its metadata, resume, refusals)."""

import json
import math

import numpy as np
import pytest

from gelgrain import __version__
from gelgrain.cli import main
from gelgrain.io.gsd import read_packing
from gelgrain.io.tables import read_csv
from gelgrain.mixture import get_mixture
from gelgrain.studies.experiment import OUTPUTS, ConfigError, read_config, resolve, to_toml
from gelgrain.studies.experiment import thresholds as th
from gelgrain.studies.thresholds import BETA_C_LEVEL, BETA_R_LEVEL

PNG = b"\x89PNG\r\n\x1a\n"

# --------------------------------------------------------------------------- configuration

def test_config_round_trip(tmp_path):
    cfg = resolve({"experiment": {"n": 250, "seeds": [4, 7], "sizes": [150, 400]},
                   "model": {"gravity": 0.03}, "lab": {"gravity_m_s2": 1.62}})
    path = tmp_path / "config.toml"
    path.write_text(to_toml(cfg))
    again = resolve(read_config(path))
    assert again == cfg
    assert again["experiment"]["seeds"] == [4, 7] and again["model"]["gravity"] == 0.03
    # the flags win over the file
    assert resolve(read_config(path), n=180)["experiment"]["n"] == 180


@pytest.mark.parametrize("given, needle", [
    ({"experiment": {"nn": 3}}, "nn"),
    ({"experiment": {"n": "many"}}, "n: got 'many'"),
    ({"experiment": {"alphas": [0.0, 1.5]}}, "alphas[1]"),
    ({"experiment": {"speeds": [1e-3, 2e-3, 3e-3, 4e-3]}}, "two decades"),
    ({"experiment": {"rate_seeds": 5}}, "rate_seeds"),
    ({"experiment": {"view_alphas": [0.7]}}, "view_alphas"),
    ({"model": {"friction_of_the_moon": 1.0}}, "friction_of_the_moon"),
    ({"model": {"tau": 5.0}}, "tau"),
    ({"model": {"gravity": 0.0}}, "gravity"),
    ({"lab": {"gravity_m_s2": -9.81}}, "gravity_m_s2"),
    ({"elsewhere": {}}, "elsewhere"),
])
def test_bad_config_key_or_value_is_named(given, needle):
    with pytest.raises(ConfigError) as e:
        resolve(given)
    assert needle in str(e.value)


def test_bad_model_value_names_the_field():
    from gelgrain.mechanics import MechanicsParams

    name = next(k for k, v in MechanicsParams().as_dict().items()
                if isinstance(v, float) and k not in ("tau", "gravity", "seed"))
    with pytest.raises(ConfigError) as e:
        resolve({"model": {name: -1.0}})
    assert name in str(e.value)


# --------------------------------------------------------------------------- thresholds

ALPHAS = [0.0, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0]


#: the slump rows' collapse level (the height of their heap at the repose angle)
HEAP = 0.7


def _slump_rows(seed, c0, c1):
    return [{"run_seed": seed, "alpha": a, "ratio": c0 + c1 * a, "collapse_level": HEAP,
             "verdict": "collapsed" if c0 + c1 * a <= HEAP else "partial",
             "heap_angle_deg": 20.0 + seed} for a in ALPHAS]


def test_thresholds_from_synthetic_rows():
    """Linear H/H0 per seed: the crossing of each level is the line's inverse; a modulus
    that steps between two grid points jumps at their middle; collapsed compressions (no
    modulus) below a fraction give 'stands from' between it and the next."""
    lines = {1: (0.1, 1.2), 2: (0.05, 1.1)}
    slump = [r for s, (c0, c1) in lines.items() for r in _slump_rows(s, c0, c1)]
    k_step, k_collapse = 6, 3
    compress = []
    for s in lines:
        for k, a in enumerate(ALPHAS):
            e = math.nan if k <= k_collapse else (1.0 if k < k_step else 10.0) * (1 + 0.01 * s)
            compress.append({"run_seed": s, "alpha": a, "E": e, "E_err": 0.01,
                             "alpha_mass": a, "alpha_number": a, "one_piece": k > k_collapse})
    shear = [{"run_seed": s, "alpha": a, "failed": k <= k_collapse, "largest_initial": 10}
             for s in lines for k, a in enumerate(ALPHAS)]
    t = th.experimental_thresholds(slump, compress, shear)
    for key, level in (("slump_partial_from", HEAP), ("slump_kept_from", th.KEEP)):
        want = [(level - c0) / c1 for c0, c1 in lines.values()]
        assert t[key]["mean"] == pytest.approx(np.mean(want))
        assert t[key]["std"] == pytest.approx(np.std(want, ddof=1))
        assert t[key]["n_seeds"] == 2
    mid_c = 0.5 * (ALPHAS[k_collapse] + ALPHAS[k_collapse + 1])
    mid_j = 0.5 * (ALPHAS[k_step - 1] + ALPHAS[k_step])
    assert t["compress_stands_from"]["mean"] == pytest.approx(mid_c)
    assert t["one_piece_compress_from"]["mean"] == pytest.approx(mid_c)
    assert t["one_piece_shear_from"]["mean"] == pytest.approx(mid_c)
    assert t["E_jump"]["mean"] == pytest.approx(mid_j)
    assert t["E_jump"]["std"] == pytest.approx(0.0)
    collapsed_angles = {s: [r["heap_angle_deg"] for r in slump if r["run_seed"] == s
                            and r["verdict"] == "collapsed"] for s in lines}
    assert t["heap_angle"]["mean"] == pytest.approx(np.mean([np.mean(v) for v in
                                                             collapsed_angles.values()]))
    # E(alpha): mean over the standing seeds; collapsed counted
    tab = th.e_alpha_table(compress)
    row = next(r for r in tab if r["alpha"] == ALPHAS[-1])
    es = [r["E"] for r in compress if r["alpha"] == ALPHAS[-1]]
    assert row["E"] == pytest.approx(np.mean(es)) and row["E_err"] == pytest.approx(
        np.std(es, ddof=1))
    assert all(r["n_collapsed"] == 2 for r in tab if r["alpha"] <= ALPHAS[k_collapse])


def test_rigidity_thresholds_and_the_criterion_followed():
    """Linear beta(alpha) per criterion: thresholds are the lines' inverses at their levels;
    an experimental threshold placed on the proxy's crossing follows the proxy."""
    slopes = {"beta_c": (0.1, 1.0), "beta_proxy": (-0.3, 1.2), "beta_central": (-0.8, 1.5),
              "beta_frictional": (-0.05, 1.0)}
    rows = [{"run_seed": s, "alpha": a, **{k: c0 + c1 * a + 0.01 * s
                                           for k, (c0, c1) in slopes.items()}}
            for s in (1, 2) for a in ALPHAS]
    rig = th.rigidity_thresholds(rows)
    levels = {"beta_c": BETA_C_LEVEL, "beta_proxy": BETA_R_LEVEL,
              "beta_central": BETA_R_LEVEL, "beta_frictional": BETA_R_LEVEL}
    for k, (c0, c1) in slopes.items():
        want = [(levels[k] - c0 - 0.01 * s) / c1 for s in (1, 2)]
        assert rig[k]["mean"] == pytest.approx(np.mean(want))
    exp = {"mean": rig["beta_proxy"]["mean"], "std": 0.001}
    text = th.criterion_sentence("x", "shape kept from", exp, rig, spacing=0.01)
    assert "follows" in text and "proxy" in text
    far = {"mean": 0.99, "std": 0.0}
    assert "apart from" in th.criterion_sentence("x", "far", far, rig, spacing=0.01)
    none = {"mean": math.nan, "std": math.nan}
    assert "not located" in th.criterion_sentence("x", "none", none, rig, spacing=0.01)


# --------------------------------------------------------------------------- the command

TINY = """
[experiment]
n = 110
seeds = [1, 2]
alphas = [0.0, 1.0]
rate_alphas = [1.0]
view_alphas = [0.0, 1.0]
stress_alphas = [1.0]
speeds = [1e-3, 3e-3, 1e-2, 1e-1]
slump_duration = 2.0
hold_time = 20.0
shear_rate = 1e-3
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("experiment")
    cfg = d / "tiny.toml"
    cfg.write_text(TINY)
    out = d / "out"
    rc = main(["experiment", "--out", str(out), "--config", str(cfg), "--workers", "0",
               "--quiet"])
    assert rc == 0
    return out, cfg


def test_command_writes_every_file_with_metadata(tiny):
    out, _ = tiny
    for name in (*OUTPUTS, "rigidity.csv"):
        assert (out / name).is_file(), name
    cfg = read_config(out / "config.toml")
    assert cfg["experiment"]["n"] == 110 and cfg["experiment"]["seeds"] == [1, 2]
    for name in OUTPUTS:
        if name.endswith(".csv"):
            hdr, rows = read_csv(out / name)
            assert hdr["gelgrain_version"] == __version__, name
            assert hdr["seeds"] == [1, 2] and hdr["config"]["experiment"]["n"] == 110, name
            assert rows, name
        if name.endswith(".png"):
            data = (out / name).read_bytes()
            assert data[:8] == PNG and f"gelgrain {__version__}".encode() in data, name
    p = read_packing(out / "slump_views.gsd", 0)
    assert p.metadata["gelgrain_version"] == __version__
    assert p.metadata["experiment_config"]["experiment"]["seeds"] == [1, 2]
    assert p.metadata["experiment_view"]["stage"] == "released"
    text = (out / "report.md").read_text()
    for section in ("Thresholds: the paper against gelgrain", "Rigidity criteria",
                    "Reduced-to-laboratory units", "Dimensionless groups", "Finite size",
                    "quasi-static check", "inertial number"):
        assert section in text, section
    # the thresholds table: number fractions are the mixture's conversion of the mass ones
    mix = get_mixture("experiment")
    _, trows = read_csv(out / "thresholds.csv")
    for r in trows:
        m = float(r["gelgrain_mean"])
        if r["unit"] == "mass fraction" and math.isfinite(m):
            assert float(r["number_mean"]) == pytest.approx(mix.convert(m, "mass", "number"))
    # the E(alpha) table is what `gelgrain labdata --simulation` reads
    from gelgrain.cli.labdata import read_simulation_table

    a, e, err = read_simulation_table(out / "e_alpha.csv")
    _, rows = read_csv(out / "e_alpha.csv")
    assert a.tolist() == [float(r["alpha"]) for r in rows]
    assert np.array_equal(np.isnan(e), [r["E"] == "nan" for r in rows]) and err is not None


def test_rerun_from_the_written_config_skips_finished_tasks(tiny, capsys):
    """--config OUT/config.toml reads the run's options back: the same tasks, all skipped."""
    out, _ = tiny
    written = out / "config.toml"
    before = written.read_text()
    assert main(["experiment", "--out", str(out), "--config", str(written), "--workers", "0",
                 "--quiet"]) == 0
    summary = json.loads((out / "store" / "experiment" / "summary.json").read_text())
    assert summary["n_computed"] == 0 and summary["n_skipped"] == summary["n_tasks"] > 0
    assert "replacing existing" in capsys.readouterr().err
    assert written.read_text() == before
    # a flag that changes it would overwrite the input: refused
    assert main(["experiment", "--out", str(out), "--config", str(written), "--n", "120",
                 "--quiet"]) == 1
    assert "config.toml" in capsys.readouterr().err and written.read_text() == before


@pytest.mark.parametrize("argv, needle", [
    (["--n", "5"], "--n"),
    (["--alphas", "0,2"], "--alphas"),
    (["--seeds", "1,1"], "--seeds"),
    (["--seeds", "a"], "--seeds"),
    (["--workers", "-1"], "--workers"),
    (["--config", "missing.toml"], "missing.toml"),
])
def test_bad_input_refused_before_work(tmp_path, capsys, argv, needle):
    out = tmp_path / "out"
    argv = [a.replace("missing.toml", str(tmp_path / "missing.toml")) for a in argv]
    assert main(["experiment", "--out", str(out), *argv]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Error: ") and needle in err
    assert not out.exists()


def test_bad_config_file_refused_before_work(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[experiment]\nn = 300\nspeed = [1e-3]\n")
    out = tmp_path / "out"
    assert main(["experiment", "--out", str(out), "--config", str(bad)]) == 1
    err = capsys.readouterr().err
    assert "--config" in err and "speed" in err and not out.exists()


def test_labdata_overlays_the_experiments_e_alpha(tiny, tmp_path):
    """`gelgrain labdata ... --simulation OUT/e_alpha.csv` draws the simulated E(alpha) on
    the recorded one."""
    from gelgrain.labdata.synthetic import make_dataset

    out, _ = tiny
    info = make_dataset(tmp_path / "data", alphas=(0.4, 0.6, 1.0), speeds=(0.1,), n_trials=1,
                        n_samples=200, seed=1)
    rc = main(["labdata", str(tmp_path / "data"), "--manifest", str(info["manifest"]),
               "--out", str(tmp_path / "lab"), "--quiet", "--no-figures", "--simulation",
               str(out / "e_alpha.csv")])
    assert rc == 0 and (tmp_path / "lab" / "lab_vs_simulation.png").read_bytes()[:8] == PNG


def test_hold_of_a_relaxed_sample_creeps_less_than_a_squeezed_one():
    """Held still, a sample relaxed at rest under its weight barely moves; the same sample
    with a still plate pushed 0.05 <d> into its top first moves (it relaxes the overlap),
    then slows down, and the plate stays loaded (the coated solid holds the squeeze)."""
    from gelgrain.mechanics import MechanicsParams, make_sample
    from gelgrain.mechanics.hold import hold
    from gelgrain.mechanics.simulation import Simulation
    from gelgrain.mechanics.walls import plate
    from gelgrain.protocols import paper_protocol

    s = make_sample(120, alpha=1.0, seed=2, bulk=paper_protocol(160, seed=2))
    prm = MechanicsParams(seed=2)
    sim = Simulation(s.packing, prm)
    sim.relax(1e-6, 20000)
    rest = sim.packing()
    top = float(np.max(rest.unwrapped_positions[:, 2] + 0.5 * rest.diameters))
    free = hold(sim, 200.0)
    sq = Simulation(rest, prm)
    sq.walls = (plate(top - 0.05, 1e-3),)  # the hold stops it
    squeezed = hold(sq, 200.0, force=lambda s, wf: -s.wall_force(wf, s.walls[0]))
    assert sq.walls[0].velocity == (0.0, 0.0, 0.0)
    assert squeezed["hold_creep_speed_first"] > 10 * free["hold_creep_speed_first"]
    assert squeezed["hold_creep_speed"] < squeezed["hold_creep_speed_first"]
    assert squeezed["hold_plate_force"][0] > 0 and squeezed["hold_plate_force"][1] > 0
    assert math.isnan(free["hold_plate_force"][0])  # no force asked for
