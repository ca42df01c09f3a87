"""Laboratory pipeline: reader, manifest, fraction conversion, aggregation, v_t, CLI."""

import csv
import json
import math

import numpy as np
import pytest

from gelgrain._version import __version__
from gelgrain.analysis.loading_rate import branch_moduli, fit_transition
from gelgrain.cli import main
from gelgrain.labdata import (
    ManifestError,
    RecordingError,
    read_manifest,
    read_recording,
)
from gelgrain.labdata.plots import plot_lab_vs_simulation
from gelgrain.labdata.report import MODULI_COLUMNS, SUMMARY_COLUMNS
from gelgrain.labdata.synthetic import make_dataset, sigmoid_modulus, synthetic_recording
from gelgrain.mixture import convert_fraction

# ---------------------------------------------------------------- reader


def _write(path, text):
    path.write_text(text)
    return path


def _rows(t, d, f, fmt="{:.6g},{:.6g},{:.6g}\n"):
    return "".join(fmt.format(*r) for r in zip(t, d, f, strict=True))


def _rows2(a, b):
    return "".join(f"{x:.6g},{y:.6g}\n" for x, y in zip(a, b, strict=True))


T = np.arange(8) * 0.5
D = np.arange(8) * 0.01  # mm
F = np.array([0.0, 0.0, 0.01, 0.05, 0.1, 0.15, 0.2, 0.25])  # N


def test_units_mm_N_and_m_mN_give_the_same_si_data(tmp_path):
    a = _write(tmp_path / "a.csv", "time [s],displacement [mm],force [N]\n" + _rows(T, D, F))
    b = _write(tmp_path / "b.txt", "# comment\nt_s  disp_m  force_mN\n"
               + _rows(T, D * 1e-3, F * 1e3, "{:.6g}  {:.6g}  {:.6g}\n"))
    ra, rb = read_recording(a), read_recording(b)
    assert ra.delimiter == "," and rb.delimiter is None
    np.testing.assert_allclose(ra.displacement, D * 1e-3)  # stored in m
    np.testing.assert_allclose(rb.displacement, D * 1e-3)
    np.testing.assert_allclose(ra.force, F)
    np.testing.assert_allclose(rb.force, F)
    np.testing.assert_allclose(rb.time, T)
    assert ra.units == {"time": "s", "displacement": "mm", "force": "N"}
    assert rb.units["force"] == "mN"
    assert list(ra.lines) == list(range(2, 10))
    assert list(rb.lines) == list(range(3, 11))


def test_units_row_semicolon_headerless_and_overrides(tmp_path):
    c = _write(tmp_path / "c.csv", "Zeit;Weg;Kraft\nms;mm;mN\n"
               + _rows(T * 1e3, D, F * 1e3, "{:.6g};{:.6g};{:.6g}\n"))
    rc = read_recording(c, columns={"time": "Zeit", "displacement": "Weg", "force": "Kraft"})
    assert rc.delimiter == ";"
    np.testing.assert_allclose(rc.time, T)
    np.testing.assert_allclose(rc.force, F)
    h = _write(tmp_path / "h.txt", _rows(T, D, F, "{:.6g}\t{:.6g}\t{:.6g}\n"))
    rh = read_recording(h)
    assert "assumed_unit:displacement=mm" in rh.flags
    np.testing.assert_allclose(rh.displacement, D * 1e-3)
    rh2 = read_recording(h, units={"displacement": "m", "force": "mN"})
    np.testing.assert_allclose(rh2.displacement, D)
    np.testing.assert_allclose(rh2.force, F * 1e-3)
    two = _write(tmp_path / "two.csv", _rows2(D, F))
    r2 = read_recording(two)
    assert r2.time is None
    np.testing.assert_allclose(r2.force, F)


def test_signs_are_normalised(tmp_path):
    p = _write(tmp_path / "neg.csv", "t,position [mm],load [N]\n" + _rows(T, 5.0 - D, -F))
    r = read_recording(p)
    assert "displacement_negated" in r.flags and "force_negated" in r.flags
    assert np.all(np.diff(r.displacement) >= 0)
    np.testing.assert_allclose(r.force, F)


HEADER = "time [s],displacement [mm],force [N]\n"


@pytest.mark.parametrize(("body", "line", "match"), [
    ("time [s],displacement [mm]\n" + _rows2(T, D), 1,
     "missing force column"),
    (HEADER + _rows(T[:4], D[:4], F[:4]) + "2.0,0.04,abc\n" + _rows(T[5:], D[5:], F[5:]), 6,
     "non-numeric value 'abc' in column 'force \\[N\\]'"),
    (HEADER + _rows(T[:3], D[:3], F[:3]) + "1.5,nan,0.05\n" + _rows(T[4:], D[4:], F[4:]), 5,
     "not finite"),
    (HEADER + _rows(T[:3], D[:3], F[:3]) + "1.5,,0.05\n" + _rows(T[4:], D[4:], F[4:]), 5,
     "missing value"),
    (HEADER + _rows(T[:3], D[:3], F[:3]) + "1.5,0.03\n" + _rows(T[4:], D[4:], F[4:]), 5,
     "2 fields; expected 3"),
    (HEADER + _rows(T, np.r_[D[:5], D[3], D[6:]], F), 7, "non-monotonic displacement"),
    (HEADER + _rows(np.r_[T[:6], T[4], T[7:]], D, F), 8, "negative time step"),
    ("time [s],displacement [furlong],force [N]\n" + _rows(T, D, F), 1, "unknown displacement"),
])
def test_bad_files_name_file_and_line(tmp_path, body, line, match):
    p = _write(tmp_path / "bad.csv", body)
    with pytest.raises(RecordingError, match=match) as info:
        read_recording(p)
    assert info.value.line == line
    assert f"bad.csv, line {line}:" in str(info.value)


def test_empty_and_short_files(tmp_path):
    with pytest.raises(RecordingError, match="no data"):
        read_recording(_write(tmp_path / "e.csv", "# nothing\n\n"))
    with pytest.raises(RecordingError, match="at least 5"):
        read_recording(_write(tmp_path / "s.csv", HEADER + _rows(T[:3], D[:3], F[:3])))


# ---------------------------------------------------------------- fractions and manifest


def test_toml_manifest_defaults_and_geometry(tmp_path):
    p = _write(tmp_path / "m.toml", """
[defaults]
alpha_kind = "number"
density_coated = 2.0
density_uncoated = 3.0
mean_grain_size_mm = 0.25

[[file]]
name = "a.csv"
alpha = 0.5
v = 0.1
trial = 2

[[file]]
name = "b.csv"
alpha = 0.5
alpha_kind = "mass"
v = 0.2
geometry = "rectangle"
""")
    m = read_manifest(p)
    a, b = m.entries
    assert m.mean_grain_size_mm == 0.25
    assert a.alpha_kind == "number" and a.trial == 2
    # number -> mass: 0.5*2 / (0.5*2 + 0.5*3) = 0.4
    assert a.alpha_mass == pytest.approx(0.4)
    assert a.geometry.area_m2 == pytest.approx(math.pi * 0.037**2)
    assert a.geometry.height_m == pytest.approx(0.042)
    assert b.alpha_number == pytest.approx((0.5 / 2.0) / (0.5 / 2.0 + 0.5 / 3.0))
    assert b.geometry.area_m2 == pytest.approx(0.0678**2)
    assert b.geometry.height_m == pytest.approx(0.0425)
    assert b.trial == 1


@pytest.mark.parametrize(("text", "match"), [
    ('[[file]]\nname = "a.csv"\nv = 0.1\n', "missing 'alpha'"),
    ('[[file]]\nname = "a.csv"\nalpha = 0.5\nv = 0.1\nalpha_kind = "volume"\n', "alpha_kind"),
    ('[[file]]\nname = "a.csv"\nalpha = 1.5\nv = 0.1\n', "alpha"),
    ('[[file]]\nname = "a.csv"\nalpha = 0.5\nspeed = 0.1\n', "unknown key"),
    ('[[file]]\nname = "a.csv"\nalpha = 0.5\nv = 0.1\n[[file]]\nname = "a.csv"\nalpha = 0.6\n'
     'v = 0.1\n', "more than once"),
    ('[[file]]\nname = "a.csv"\nalpha = 0.5\nv = -1\n', "v"),
])
def test_manifest_errors(tmp_path, text, match):
    with pytest.raises(ManifestError, match=match):
        read_manifest(_write(tmp_path / "m.toml", text))


def test_csv_manifest_and_line_numbers(tmp_path):
    p = _write(tmp_path / "m.csv", "file,alpha,alpha_kind,v,trial,height\n"
               "a.csv,0.6,mass,0.01,1,\n# comment\nb.csv,0.6,mass,0.01,2,40\n")
    m = read_manifest(p)
    assert [e.line for e in m.entries] == [2, 4]
    assert m.entries[0].geometry.height == 42.0 and m.entries[1].geometry.height == 40.0
    bad = _write(tmp_path / "bad.csv", "file,alpha,v\na.csv,0.5,0.1\nb.csv,x,0.1\n")
    with pytest.raises(ManifestError, match="line 3: alpha = 'x' is not a number"):
        read_manifest(bad)


# ---------------------------------------------------------------- aggregation and v_t


def test_sigmoid_transition_recovered():
    v = np.array([0.005, 0.02, 0.05, 0.1, 0.2, 0.4, 1.0, 2.0])
    e1 = sigmoid_modulus(v, 20e3, 100e3, 0.2, 0.15)
    e2 = sigmoid_modulus(v, 60e3, 300e3, 0.2, 0.15)
    rng = np.random.default_rng(0)
    rows = [{"v": vi, "E1": a * (1 + 0.01 * rng.standard_normal()), "E1_err": 0.01 * a,
             "E2": b * (1 + 0.01 * rng.standard_normal()), "E2_err": 0.01 * b}
            for vi, a, b in zip(v, e1, e2, strict=True)]
    tr = fit_transition(rows, mean_grain_size_mm=0.2)
    assert tr.ok
    assert abs(tr.v_t - 0.2) < 3 * tr.v_t_err
    assert tr.v_t == pytest.approx(0.2, rel=0.1)
    assert tr.tau == pytest.approx(0.2 / tr.v_t)
    assert tr.bracket == (pytest.approx(0.2), pytest.approx(0.4)) or tr.bracket == (
        pytest.approx(0.1), pytest.approx(0.2))
    lo, hi = tr.branches["E2"][:2]
    assert lo == pytest.approx(60e3, rel=0.03) and hi == pytest.approx(300e3, rel=0.03)
    assert not fit_transition(rows[:3]).ok  # too few speeds


def test_branch_moduli_by_hand():
    summary = [
        {"v": 1.0, "alpha": 0.4, "n_fitted": 2, "E_mean": 10.0, "E_sem": 3.0},
        {"v": 1.0, "alpha": 0.5, "n_fitted": 2, "E_mean": 20.0, "E_sem": 4.0},
        {"v": 1.0, "alpha": 0.55, "n_fitted": 2, "E_mean": 99.0, "E_sem": 1.0},
        {"v": 1.0, "alpha": 1.0, "n_fitted": 1, "E_mean": 50.0, "E_sem": 2.0},
        {"v": 1.0, "alpha": 0.3, "n_fitted": 0, "E_mean": math.nan, "E_sem": math.nan},
    ]
    (row,) = branch_moduli(summary)
    assert row["E1"] == 15.0 and row["E1_err"] == pytest.approx(5.0 / 2)  # sqrt(9+16)/2
    assert (row["E1_min"], row["E1_max"], row["E1_n_alpha"]) == (10.0, 20.0, 2)
    assert row["E2"] == 50.0 and row["E2_n_alpha"] == 1
    (row,) = branch_moduli(summary, e1_range=(0.3, 0.55))
    assert row["E1"] == pytest.approx((10 + 20 + 99) / 3)


# ---------------------------------------------------------------- end to end


@pytest.fixture(scope="module")
def lab_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    info = make_dataset(root / "data", alphas=(0.3, 0.4, 0.5, 0.6, 1.0),
                        speeds=(0.01, 0.05, 0.1, 0.2, 0.4, 1.0), n_trials=2, n_samples=300,
                        width=0.15, seed=3)
    rc = main(["labdata", str(root / "data"), "--manifest", str(info["manifest"]), "--out",
               str(root / "out"), "--quiet", "--grain-size", "0.2"])
    assert rc == 0
    return root, info


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_cli_end_to_end(lab_run):
    root, info = lab_run
    out = root / "out"
    for name in ("moduli.csv", "summary.csv", "speeds.csv", "lab.json", "report.md",
                 "fig2b_stress_strain.png", "fig2c_modulus_alpha.png", "fig2d_moduli_speed.png"):
        assert (out / name).stat().st_size > 0, name
    mod = _read_csv(out / "moduli.csv")
    assert list(mod[0]) == MODULI_COLUMNS
    assert len(mod) == len(info["files"])
    truth = {r["file"]: r for r in info["files"]}
    z = []
    for r in mod:
        t = truth[r["file"]]
        assert float(r["alpha"]) == pytest.approx(t["alpha"])
        assert float(r["alpha_number"]) == pytest.approx(
            convert_fraction(t["alpha"], "mass", "number"))
        if t["alpha"] <= 0.3:  # collapsed: flagged, not fitted
            assert "collapsed" in r["flags"] and r["E"] == ""
        else:
            assert r["E"] != "" and float(r["eps_start"]) < float(r["eps_end"])
            z.append((float(r["E"]) - t["E"]) / float(r["E_err"]))
    assert np.mean(np.abs(z) < 3) >= 0.9
    summ = _read_csv(out / "summary.csv")
    assert list(summ[0]) == SUMMARY_COLUMNS
    # summary = statistics of the moduli.csv rows of its group
    g = [float(r["E"]) for r in mod if float(r["alpha"]) == 0.6 and float(r["v"]) == 0.2]
    s = next(r for r in summ if float(r["alpha"]) == 0.6 and float(r["v"]) == 0.2)
    assert float(s["E_mean"]) == pytest.approx(np.mean(g), rel=1e-5)
    assert float(s["E_min"]) == pytest.approx(min(g), rel=1e-5)
    assert float(s["E_std"]) == pytest.approx(np.std(g, ddof=1), rel=1e-4)
    speeds = _read_csv(out / "speeds.csv")
    for r in speeds:
        assert float(r["E1"]) < float(r["E2"])
    meta = json.loads((out / "lab.json").read_text())
    assert meta["gelgrain_version"] == __version__
    tr = meta["transition"]
    assert tr["ok"]
    assert abs(tr["v_t"] - 0.2) < max(3 * tr["v_t_err"], 0.02)
    assert tr["tau"] == pytest.approx(0.2 / tr["v_t"])
    assert "v_t" in (out / "report.md").read_text()


def test_cli_bad_file_stops_or_is_skipped(lab_run, tmp_path, capsys):
    root, info = lab_run
    data = root / "data"
    bad = info["files"][5]["file"]
    lines = (data / bad).read_text().splitlines()
    lines[10] = lines[10].replace(lines[10].split(",")[-1] if "," in lines[10]
                                  else lines[10].split()[-1], "oops")
    (tmp_path / "data").mkdir()
    for r in info["files"][:12]:
        (tmp_path / "data" / r["file"]).write_text((data / r["file"]).read_text())
    (tmp_path / "data" / bad).write_text("\n".join(lines) + "\n")
    man = tmp_path / "m.csv"
    man.write_text("file,alpha,v,trial\n" + "".join(
        f"{r['file']},{r['alpha']},{r['v']},{r['trial']}\n" for r in info["files"][:12]))
    rc = main(["labdata", str(tmp_path / "data"), "--manifest", str(man), "--out",
               str(tmp_path / "o1"), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 1 and bad in err and "line 11" in err and "non-numeric" in err
    rc = main(["labdata", str(tmp_path / "data"), "--manifest", str(man), "--out",
               str(tmp_path / "o2"), "--quiet", "--no-figures", "--skip-bad"])
    assert rc == 0
    mod = _read_csv(tmp_path / "o2" / "moduli.csv")
    row = next(r for r in mod if r["file"] == bad)
    assert row["flags"].startswith("error:") and "line 11" in row["flags"]
    assert sum(r["E"] != "" for r in mod) >= 6


def test_synthetic_recording_geometry():
    t, d, f = synthetic_recording(50e3, v_mm_s=0.1, n_samples=100, pre_strain=0.0,
                                  max_strain=0.01, toe_strain=0.0, noise_N=0.0,
                                  baseline_N=0.0, resolution_N=0.0)
    assert d[-1] == pytest.approx(0.42) and t[-1] == pytest.approx(4.2)
    # linear region: F = E * eps * A0
    assert f[-1] == pytest.approx(50e3 * 0.01 * math.pi * 0.037**2, rel=1e-9)


def test_overlay_plot_returns_axes():
    ax = plot_lab_vs_simulation([0.4, 0.6, 1.0], [2e4, 6e4, 6.5e4], [0.4, 0.6, 1.0],
                                [0.01, 0.05, 0.06])
    assert len(ax.lines) >= 2 and ax.get_ylabel() == r"$E / E_{max}$"
    ax2 = plot_lab_vs_simulation([0.4, 1.0], [1.0, 2.0], [0.4, 1.0], [3.0, 4.0], ax=ax,
                                 normalize=False)
    assert ax2 is ax


def test_cli_overlay_with_simulation_table(lab_run, tmp_path):
    """`gelgrain labdata --simulation compress.csv` overlays the simulated E(alpha)."""
    from gelgrain.cli.labdata import read_simulation_table

    root, info = lab_run
    sim = tmp_path / "compress.csv"
    sim.write_text("# gelgrain_version: test\nalpha,n,E,E_err\n0.4,600,0.02,0.001\n"
                   "0.6,600,0.03,0.001\n1.0,600,0.045,0.002\n")
    a, E, err = read_simulation_table(sim)
    assert list(a) == [0.4, 0.6, 1.0] and list(E) == [0.02, 0.03, 0.045] and err[2] == 0.002
    rc = main(["labdata", str(root / "data"), "--manifest", str(info["manifest"]), "--out",
               str(tmp_path / "o"), "--quiet", "--simulation", str(sim),
               "--overlay-speed", "0.1"])
    assert rc == 0 and (tmp_path / "o" / "lab_vs_simulation.png").stat().st_size > 1000
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n1,2\n")
    with pytest.raises(ValueError, match="needs columns 'alpha' and 'E'"):
        read_simulation_table(bad)
