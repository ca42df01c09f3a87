"""The rigidity study inside ``gelgrain reproduce``: rigidity.csv, rigidity.png, the report
section, and the same table in process and through the sweep layer."""

from __future__ import annotations

import csv
import json
import math
import shutil

import numpy as np
import pytest

from gelgrain import __version__
from gelgrain.cli import main
from gelgrain.studies.percolation import StudyParams, get_packing, run_config
from gelgrain.studies.rigidity import (
    SAMPLE_COLUMNS,
    TABLE_COLUMNS,
    aggregate_rigidity,
    modulus_jump,
    modulus_onset,
    rigidity_thresholds,
    split_rows,
)

ALPHAS = [0.0, 0.2, 0.4, 0.6, 0.7, 0.8, 0.9, 1.0]
STUDY = {"n": 500, "n_configs": 1, "n_replacements": 2, "alphas": ALPHAS, "rcs": [1.05],
         "rigidity_draws": 1}
SEED = 3


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    d = tmp_path_factory.mktemp("rig_packings")
    get_packing(0, STUDY, SEED, d)
    return d


@pytest.fixture(scope="module")
def rig(cache):
    rows = run_config(0, STUDY, SEED, packing_dir=cache)
    samples, rig_rows = split_rows(rows)
    return samples, rig_rows


def _by_alpha(rig_rows):
    return {r["alpha"]: r for r in rig_rows}


def test_rows_split_and_complete(rig):
    samples, rows = rig
    # percolation rows: 2 draws x 8 alphas; rigidity rows: the first draw only
    assert len(samples) == 2 * len(ALPHAS) and all("table" not in r for r in samples)
    assert len(rows) == len(ALPHAS)
    assert {r["replacement"] for r in rows} == {0}
    for r in rows:
        assert set(SAMPLE_COLUMNS) <= set(r)
        assert r["n_coated"] == round(r["alpha"] * 500)
        for q in ("beta_proxy", "beta_central", "beta_frictional"):
            assert 0.0 <= r[q] <= 1.0
        assert r["fire_converged"] and r["fire_fmax"] < 1e-6
    # the proxy value is the percolation study's beta_r of the same draw (same definition)
    br = {r["alpha"]: r["beta_r"] for r in samples if r["replacement"] == 0}
    for r in rows:
        assert r["beta_proxy"] == pytest.approx(br[r["alpha"]], abs=1e-12)


def test_moduli_physics(rig):
    _, rows = rig
    by = _by_alpha(rows)
    # no coated bond at alpha = 0: the coated network has no stiffness at all
    for q in ("G_network", "E_network", "Ez_network"):
        assert abs(by[0.0][q]) < 1e-8
        assert by[1.0][q] > 1e-3
    # the coated spring network is stiff exactly when the central-force game finds a rigid
    # cluster that wraps the periodic box (springs at rest length = central-force rigidity);
    # "~0": the tether leaves a modulus of the order of 1e-9 of the bond stiffness
    for r in rows:
        assert (r["G_network"] > 1e-3 * by[1.0]["G_network"]) == r["wrap_central"], r["alpha"]
    # a stress-free spring network has a positive semidefinite Hessian: no negative modulus
    # (beyond solver noise), also near the threshold where CG alone struggles
    for r in rows:
        assert min(r["G_network"], r["E_network"]) > -1e-8, r["alpha"]
    # the attraction makes the relaxed packing stiffer
    for q in ("G_relaxed", "E_relaxed"):
        assert by[1.0][q] > by[0.0][q] > 0.0
    # all-coated network vs the relaxed packing with the well k_att = 0.1 < k: the spring
    # network (unit springs on every coated bond) is the stiffer one
    assert by[1.0]["G_network"] > by[1.0]["G_relaxed"]


def test_frictional_rigidity_sets_in_earlier(rig):
    _, rows = rig
    table = aggregate_rigidity(rows, StudyParams.from_dict(STUDY))
    th = rigidity_thresholds(table)
    assert th["beta_frictional"] is not None and th["beta_central"] is not None
    assert th["beta_frictional"] < th["beta_central"]
    # Laman counting needs z >= 6 on the coated network, the body-bar count z >= 4
    by = _by_alpha(rows)
    assert by[1.0]["beta_central"] > 0.5 and by[1.0]["beta_frictional"] > 0.5
    assert by[0.0]["beta_central"] == 0.0 and by[0.0]["beta_frictional"] == 0.0
    # the network modulus departs from 0 within a grid step of the central-force threshold
    assert th["G_network"] is not None
    assert abs(th["G_network"] - th["beta_central"]) <= 0.1 + 1e-9


def test_aggregate_by_hand():
    params = StudyParams(n=10, n_configs=2, n_replacements=1, alphas=[0.5], rcs=[1.05])
    base = {k: 0.0 for k in SAMPLE_COLUMNS}
    rows = [dict(base, alpha=0.5, beta_central=0.2, G_network=1.0, wrap_central=True,
                 wrap_frictional=False, fire_converged=True),
            dict(base, alpha=0.5, beta_central=0.6, G_network=3.0, wrap_central=False,
                 wrap_frictional=False, fire_converged=True, beta_frictional=float("nan"))]
    (t,) = aggregate_rigidity(rows, params)
    assert list(t) == list(TABLE_COLUMNS)
    assert t["n_samples"] == 2 and t["fraction"] == "number" and t["rc"] == 1.05
    assert t["beta_central_mean"] == pytest.approx(0.4)
    assert t["beta_central_std"] == pytest.approx(np.std([0.2, 0.6], ddof=1))
    assert t["G_network_mean"] == pytest.approx(2.0)
    # a NaN sample (a failed game) is left out of that criterion only
    assert t["beta_frictional_mean"] == 0.0 and t["beta_frictional_std"] == 0.0
    assert t["wrap_central_fraction"] == 0.5 and t["fire_converged_fraction"] == 1.0


def test_threshold_definitions_by_hand():
    a = [0.0, 0.2, 0.4, 0.6, 0.8]
    # ~0 up to 0.4, then rising: onset where 5% of the rise is reached, jump at the step
    g = [0.0, 1e-12, 1e-12, 0.5, 1.0]
    assert modulus_onset(a, g) == pytest.approx(0.4 + 0.2 * 0.05 / 0.5)
    assert modulus_jump(a, g) == pytest.approx(0.5)
    # a baseline is subtracted (jammed packing: finite modulus already at alpha = 0)
    assert modulus_onset(a, [1.0, 1.0, 1.0, 2.0, 3.0]) == pytest.approx(0.4 + 0.2 * 0.1)
    assert modulus_onset(a, [0.0] * 5) is None and modulus_jump(a, [0.0] * 5) is None
    assert modulus_jump([0.5], [1.0]) is None
    # a NaN (a state without moduli, e.g. an unconverged relaxation) is left out, not read as 0
    g_nan = [0.0, float("nan"), 1e-12, 0.5, 1.0]
    assert modulus_onset(a, g_nan) == pytest.approx(modulus_onset(a, g))
    assert modulus_jump(a, g_nan) == pytest.approx(0.5)
    # ... but a crossing or a jump next to a hole cannot be located
    g_hole = [0.0, 1e-12, float("nan"), 0.5, 1.0]
    assert modulus_onset(a, g_hole) is None
    assert modulus_jump(a, [0.0, 1e-12, float("nan"), 1.0, 1.0]) is None


def test_unconverged_relaxation_gets_no_moduli(cache):
    """A relaxation stopped by its step cap is not an equilibrium: NaN relaxed moduli, the
    rest of the sample (games, network moduli) as with a converged one."""
    from gelgrain.mixture import replacement_order
    from gelgrain.studies.rigidity import rigidity_sample

    p, _ = get_packing(0, STUDY, SEED, cache)
    order = replacement_order(p.n, seed=1)
    capped = rigidity_sample(p, order, 0.8, StudyParams.from_dict({**STUDY,
                                                                  "rigidity_max_steps": 2}))
    full = rigidity_sample(p, order, 0.8, StudyParams.from_dict(STUDY))
    assert not capped["fire_converged"] and full["fire_converged"]
    for q in ("G_relaxed", "E_relaxed", "Ez_relaxed", "K_relaxed"):
        assert math.isnan(capped[q]) and full[q] > 0
    for q in ("beta_central", "beta_frictional", "G_network"):
        assert capped[q] == full[q]


def test_params_validation():
    with pytest.raises(ValueError, match="rigidity_alphas"):
        StudyParams(alphas=[0.2, 0.4], rigidity_alphas=[0.3])
    with pytest.raises(ValueError, match="rigidity_draws"):
        StudyParams(n_replacements=2, rigidity_draws=3)
    with pytest.raises(ValueError, match="rigidity_ftol"):
        StudyParams(rigidity_ftol=0.0)
    with pytest.raises(TypeError, match="rigidity"):
        StudyParams(rigidity="yes")
    p = StudyParams(alphas=[0.2, 0.4, 0.6], rigidity_alphas=[0.6, 0.2])
    assert p.rigidity_grid() == [0.2, 0.6]
    assert StudyParams(alphas=[0.2, 0.4], rigidity=False).rigidity_grid() == []
    assert StudyParams(alphas=[0.2, 0.4]).rigidity_grid() == [0.2, 0.4]


def _seed_cache(cache, out):
    (out / "packings").mkdir(parents=True, exist_ok=True)
    for f in cache.glob("*.gsd"):
        shutil.copy(f, out / "packings" / f.name)


ARGV = ["reproduce", "--n", "500", "--configs", "1", "--replacements", "2",
        "--alphas", "0.0,0.6,0.8,1.0", "--rc", "1.05", "--seed", str(SEED), "--quiet"]


def _read(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_cli_writes_rigidity_outputs_and_sweep_path_matches(cache, tmp_path):
    plain, swept = tmp_path / "plain", tmp_path / "swept"
    for out in (plain, swept):
        _seed_cache(cache, out)
    assert main([*ARGV, "--out", str(plain)]) == 0
    assert main([*ARGV, "--out", str(swept), "--workers", "0"]) == 0
    t = _read(plain / "rigidity.csv")
    assert list(t[0]) == list(TABLE_COLUMNS)
    assert [float(r["alpha"]) for r in t] == [0.0, 0.6, 0.8, 1.0]
    assert all(int(r["n_samples"]) == 1 for r in t)
    assert float(t[0]["G_network_mean"]) == 0.0 and float(t[-1]["G_network_mean"]) > 1e-3
    assert float(t[-1]["G_relaxed_mean"]) > float(t[0]["G_relaxed_mean"])
    # same table in process and through gelgrain.sweep (resumable store)
    assert (plain / "rigidity.csv").read_text() == (swept / "rigidity.csv").read_text()
    assert (plain / "percolation.csv").read_text() == (swept / "percolation.csv").read_text()
    s = _read(plain / "rigidity_samples.csv")
    assert list(s[0]) == list(SAMPLE_COLUMNS) and len(s) == 4
    png = (plain / "rigidity.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    rep = (plain / "report.md").read_text()
    assert "## Rigidity" in rep and "rigidity.png" in rep and "central-force pebble game" in rep
    assert "0.5-0.6" in rep and "~0.6" in rep
    meta = json.loads((plain / "percolation.json").read_text())
    th = meta["rigidity"]["thresholds"]
    assert set(th) >= {"beta_proxy", "beta_central", "beta_frictional", "G_network",
                       "G_relaxed"}
    assert meta["parameters"]["rigidity_draws"] == 1 and meta["gelgrain_version"] == __version__
    # the percolation table is unchanged by the rigidity study (legacy columns)
    assert "beta_central_mean" not in (plain / "percolation.csv").read_text()


def test_cli_rigidity_options(cache, tmp_path, capsys):
    out = tmp_path / "off"
    _seed_cache(cache, out)
    assert main([*ARGV, "--out", str(out), "--no-rigidity"]) == 0
    assert (out / "percolation.csv").exists() and not (out / "rigidity.csv").exists()
    assert "## Rigidity" not in (out / "report.md").read_text()
    two = tmp_path / "two"
    _seed_cache(cache, two)
    assert main([*ARGV, "--out", str(two), "--rigidity-draws", "2",
                 "--rigidity-alphas", "0.0,1.0", "--rigidity-max-steps", "5"]) == 0
    t = _read(two / "rigidity.csv")
    assert [float(r["alpha"]) for r in t] == [0.0, 1.0]
    assert all(int(r["n_samples"]) == 2 for r in t)
    # 5 FIRE steps do not relax the packing: recorded, not hidden
    assert all(float(r["fire_converged_fraction"]) == 0.0 for r in t)
    assert json.loads((two / "percolation.json").read_text())["parameters"][
        "rigidity_max_steps"] == 5
    assert {int(r["replacement"]) for r in _read(two / "rigidity_samples.csv")} == {0, 1}
    capsys.readouterr()
    assert main([*ARGV, "--out", str(two), "--rigidity-draws", "3"]) == 1
    assert "--rigidity-draws" in capsys.readouterr().err
    assert main([*ARGV, "--out", str(two), "--rigidity-alphas", "0.5"]) == 1
    assert "--rigidity-alphas" in capsys.readouterr().err


def test_cli_default_rigidity_alphas():
    import argparse

    from gelgrain.cli import reproduce as cli

    ap = argparse.ArgumentParser()
    cli.add_parser(ap.add_subparsers())
    opts = cli.resolve(ap.parse_args(["reproduce"]))
    assert opts["rigidity"] is True and opts["rigidity_draws"] == 1
    assert opts["rigidity_alphas"] == pytest.approx([0.1 * k for k in range(1, 11)])
    assert all(any(math.isclose(a, b) for b in opts["alphas"]) for a in opts["rigidity_alphas"])
    opts = cli.resolve(ap.parse_args(["reproduce", "--alphas", "0.3,0.5"]))
    assert opts["rigidity_alphas"] is None  # then: all of --alphas


def test_rigidity_figure_marks_thresholds():
    from gelgrain import plot

    a = [0.0, 0.5, 1.0]
    crit = {"central": ([0.0, 0.1, 0.9], [0.0, 0.05, 0.02], 0.53),
            "frictional": ([0.0, 0.8, 0.95], [0.0, 0.1, 0.01], None)}
    mod = {"G network": ([0.0, 0.0, 0.1], [0.0, 0.0, 0.01], 0.6),
           "G relaxed": ([0.01, 0.02, 0.03], [0.0, 0.0, 0.0], None, [True, False, True])}
    ax1, ax2 = plot.rigidity_summary(a, crit, mod, level=0.15)
    # the unconverged point is marked with an open marker at its alpha
    (hollow,) = [ln for ln in ax2.get_lines() if ln.get_markerfacecolor() == "white"]
    assert list(hollow.get_xdata()) == [0.5]
    assert ax2.get_yscale() == "log"
    xs1 = sorted(ln.get_xdata()[0] for ln in ax1.get_lines() if ln.get_linestyle() == ":")
    assert xs1 == pytest.approx([0.53])
    xs2 = [ln.get_xdata()[0] for ln in ax2.get_lines() if ln.get_linestyle() == ":"]
    assert xs2 == pytest.approx([0.6])
    # the level line of the criteria
    assert any(ln.get_linestyle() == "--" and ln.get_ydata()[0] == 0.15 for ln in ax1.get_lines())
    # zero moduli are drawn at the floor, not lost on the log axis
    (curve,) = [ln for ln in ax2.get_lines() if ln.get_label().startswith("G network")]
    assert np.all(np.asarray(curve.get_ydata()) > 0)


@pytest.mark.slow
def test_two_dask_workers_give_the_in_process_rigidity_table(tmp_path):
    """Two configurations on a LocalCluster of 2 worker processes: the same rigidity.csv and
    percolation.csv as the in-process run (seeds from SeedSequence, deterministic kernels)."""
    pytest.importorskip("distributed")
    argv = ["reproduce", "--n", "300", "--configs", "2", "--replacements", "1",
            "--alphas", "0.0,0.8,1.0", "--rc", "1.05", "--seed", "5", "--rigidity-configs", "2",
            "--quiet"]
    plain, dask = tmp_path / "plain", tmp_path / "dask"
    assert main([*argv, "--out", str(plain)]) == 0
    (dask / "packings").mkdir(parents=True)
    for f in (plain / "packings").glob("*.gsd"):
        shutil.copy(f, dask / "packings" / f.name)
    assert main([*argv, "--out", str(dask), "--workers", "2"]) == 0
    t = _read(plain / "rigidity.csv")
    assert all(int(r["n_samples"]) == 2 for r in t)
    assert (plain / "rigidity.csv").read_text() == (dask / "rigidity.csv").read_text()
    assert (plain / "percolation.csv").read_text() == (dask / "percolation.csv").read_text()


def test_rigidity_samples_report_progress(cache):
    """analyze_packing tells its progress callback of every rigidity sample before it runs
    (the in-process reproduce shows it on its bar), and the rows do not depend on it."""
    from gelgrain.studies.percolation import analyze_packing

    p, _ = get_packing(0, STUDY, SEED, cache)
    params = {**STUDY, "rigidity_alphas": [0.6, 0.9], "rigidity_max_steps": 2}
    said = []
    rows = analyze_packing(p, 0, params, SEED, progress=said.append)
    assert said == ["rigidity: draw 0, alpha 0.60 (1/2)", "rigidity: draw 0, alpha 0.90 (2/2)"]
    def timeless(rs):  # repr: the capped FIRE leaves NaN moduli; wall times differ
        return repr([{k: v for k, v in r.items() if not k.endswith("time_s")} for r in rs])

    assert timeless(rows) == timeless(analyze_packing(p, 0, params, SEED))
