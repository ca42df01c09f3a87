"""The study driver and ``gelgrain reproduce`` end to end on a tiny system."""

from __future__ import annotations

import csv
import json
import math
import shutil

import gsd.hoomd
import numpy as np
import pytest

from gelgrain import __version__
from gelgrain.cli import main
from gelgrain.cli.reproduce import parse_alphas
from gelgrain.studies.percolation import (
    CSV_COLUMNS,
    StudyParams,
    aggregate,
    get_packing,
    packing_path,
    packing_seed,
    run_config,
)
from gelgrain.studies.percolation.packings import _packing_matches
from gelgrain.studies.thresholds import crossing

TINY = {"n": 300, "n_configs": 1, "n_replacements": 2, "alphas": [0.2, 0.4, 0.6],
        "rcs": [1.05, 1.1], "rigidity": False}  # rigidity study: test_reproduce_rigidity.py


def test_parse_alphas():
    a = parse_alphas("0.05:1.0:0.05")
    assert len(a) == 20 and a[0] == 0.05 and a[-1] == 1.0 and a[5] == 0.3
    assert parse_alphas("0.2,0.3") == [0.2, 0.3]
    assert parse_alphas([0.1, 0.5]) == [0.1, 0.5]
    with pytest.raises(ValueError, match="alphas"):
        parse_alphas("0.1:0.5")
    with pytest.raises(ValueError, match="alphas"):
        parse_alphas("0.5:0.1:0.1")


def test_study_params_validation():
    with pytest.raises(ValueError, match="alphas"):
        StudyParams(alphas=[0.2, 1.5])
    with pytest.raises(ValueError, match="rc"):
        StudyParams(rcs=[1.05, 0.98])
    with pytest.raises(ValueError, match="n_configs"):
        StudyParams(n_configs=0)
    with pytest.raises(ValueError, match="unknown"):
        StudyParams.from_dict({"n": 100, "bogus": 1})
    p = StudyParams.from_dict(TINY)
    assert StudyParams.from_dict(p.to_dict()) == p


def test_aggregate_and_crossing_by_hand():
    rows = [{"rc": 1.05, "alpha": 0.3, "beta_c": b, "z_cluster": z, "beta_r": 0.0,
             "wrap_c": w, "wrap_r": False}
            for b, z, w in ((0.2, 2.0, False), (0.6, 3.0, True), (0.7, 2.5, True))]
    (r,) = aggregate(rows, 1.05, [0.3])
    assert r["n_samples"] == 3
    assert r["beta_c_mean"] == pytest.approx(0.5)
    assert r["beta_c_std"] == pytest.approx(np.std([0.2, 0.6, 0.7], ddof=1))
    assert r["z_cluster_mean"] == pytest.approx(2.5)
    assert r["wrap_c_fraction"] == pytest.approx(2 / 3)
    assert list(r) == list(CSV_COLUMNS)
    assert aggregate(rows, 1.10, [0.3]) == []
    assert crossing([0.1, 0.2, 0.3], [0.0, 0.2, 0.6], 0.4) == pytest.approx(0.25)
    assert crossing([0.1, 0.2], [0.0, 0.1], 0.5) is None
    # NaN is a hole: leading holes are skipped, a crossing right after one is not located
    nan = float("nan")
    assert crossing([0.1, 0.2, 0.3], [nan, 0.2, 0.6], 0.4) == pytest.approx(0.25)
    assert crossing([0.1, 0.2, 0.3], [0.0, nan, 0.6], 0.4) is None
    assert crossing([0.1, 0.2], [nan, nan], 0.4) is None


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A directory holding the packing of configuration 0 of TINY with seed 4 (made once)."""
    d = tmp_path_factory.mktemp("packings")
    _, reused = get_packing(0, TINY, 4, d)
    assert not reused
    return d


def _seed_cache(cache, out):
    """Copy the cached packing where `gelgrain reproduce --out out` looks for it."""
    (out / "packings").mkdir(parents=True, exist_ok=True)
    for f in cache.glob("*.gsd"):
        shutil.copy(f, out / "packings" / f.name)


def test_run_config_is_pure_and_complete(cache):
    rows = run_config(0, TINY, 4, packing_dir=cache)
    assert len(rows) == 2 * 3 * 2  # draws x alphas x rc
    assert rows == run_config(0, TINY, 4, packing_dir=cache)  # same inputs, same rows
    for r in rows:
        assert r["n"] == 300 and r["n_coated"] == round(r["alpha"] * 300)
        assert 0.0 <= r["beta_r"] <= 1.0 and 0.0 < r["beta_c"] <= 1.0
    # a larger r_c can only add contacts: bigger clusters for the same draw
    for a in TINY["alphas"]:
        for d in range(2):
            b = {r["rc"]: r["beta_c"] for r in rows if r["alpha"] == a and r["replacement"] == d}
            assert b[1.1] >= b[1.05]


def test_packing_cache_reuse_and_not_gsd(cache, tmp_path):
    params = StudyParams.from_dict(TINY)
    path = packing_path(cache, params, 4, 0)
    assert path.exists() and "n300" in path.name and "seed4" in path.name
    p, reused = get_packing(0, params, 4, cache)
    assert reused and p.n == 300 and p.metadata["study"] == {"seed": 4, "config": 0}
    # a file whose metadata disagrees with the parameters is not reused
    assert _packing_matches(p, params, packing_seed(4, 0))
    assert not _packing_matches(p, params, packing_seed(5, 0))
    assert not _packing_matches(p, StudyParams.from_dict({**TINY, "polydispersity": 0.1}),
                                packing_seed(4, 0))
    assert not _packing_matches(p, StudyParams.from_dict({**TINY, "n": 200}), packing_seed(4, 0))
    other = p.copy()
    other.metadata["parameters"]["variant"] = "not-the-default-minimiser"
    assert not _packing_matches(other, params, packing_seed(4, 0))
    path = packing_path(tmp_path, params, 4, 0)
    path.write_text("this is not a GSD file\n")
    with pytest.raises(ValueError, match="not a readable GSD"):
        get_packing(0, params, 4, tmp_path)


def test_cli_end_to_end(cache, tmp_path):
    out = tmp_path / "res"
    _seed_cache(cache, out)
    argv = ["reproduce", "--n", "300", "--configs", "1", "--replacements", "2",
            "--alphas", "0.2:0.6:0.1", "--rc", "1.05", "1.1", "--seed", "4", "--out", str(out),
            "--quiet", "--rigidity-alphas", "0.6"]  # one rigidity sample: the outputs exist
    assert main(argv) == 0
    with open(out / "percolation.csv") as fh:
        rd = csv.reader(fh)
        header = next(rd)
        body = list(rd)
    assert header == list(CSV_COLUMNS)
    assert [float(r[0]) for r in body] == [0.2, 0.3, 0.4, 0.5, 0.6]
    assert all(int(r[1]) == 2 for r in body)
    for name in ("beta_c.png", "beta_r.png", "clusters_alpha0.20.png", "clusters_alpha0.30.png",
                 "rigid_alpha0.50.png", "rigid_alpha0.60.png", "report.md", "samples.csv",
                 "percolation_rc1.05.csv", "percolation_rc1.10.csv", "percolation.json",
                 "rigidity.csv", "rigidity.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "beta_c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    meta = json.loads((out / "percolation.json").read_text())
    assert meta["seed"] == 4 and meta["gelgrain_version"] == __version__
    assert meta["parameters"]["n"] == 300 and meta["packings_reused"] == 1
    rep = (out / "report.md").read_text()
    assert "2.77" in rep and "beta_r at alpha 0.6" in rep and __version__ in rep
    with gsd.hoomd.open(out / "snapshot_alpha0.30.gsd") as f:
        fr = f[0]
        coated = np.asarray(fr.log["particles/coated"]).astype(bool)
        cid = np.asarray(fr.log["particles/cluster_id"])
        rigid = np.asarray(fr.log["particles/rigid"]).astype(bool)
    assert coated.sum() == 90
    assert np.all((cid >= 0) == coated) and not np.any(rigid & ~coated)
    # the csv row at 0.3 for this (config 0, draw 0) sample is consistent with the snapshot
    snap = next(s for s in meta["snapshots"] if math.isclose(s["alpha"], 0.3))
    assert snap["beta_c"] == pytest.approx(np.bincount(cid[coated]).max() / 90)
    # a second run gives the same table
    assert main(argv) == 0
    assert (out / "percolation.csv").read_text().splitlines()[1:] == [
        ",".join(r) for r in body]


def test_cli_toml_config_and_flags_win(cache, tmp_path):
    cfg = tmp_path / "study.toml"
    out = tmp_path / "o"
    _seed_cache(cache, out)
    cfg.write_text(f'n = 300\nconfigs = 1\nreplacements = 1\nalphas = "0.3,0.6"\n'
                   f'rc = 1.05\nseed = 4\nout = "{out.as_posix()}"\n')
    assert main(["reproduce", "--config", str(cfg), "--replacements", "3", "--quiet",
                 "--no-rigidity"]) == 0
    meta = json.loads((out / "percolation.json").read_text())
    assert meta["parameters"]["n"] == 300 and meta["parameters"]["n_replacements"] == 3
    assert meta["parameters"]["alphas"] == [0.3, 0.6] and meta["seed"] == 4
    assert meta["parameters"]["rcs"] == [1.05] and meta["packings_reused"] == 1
    with open(out / "percolation.csv") as fh:
        assert [int(r["n_samples"]) for r in csv.DictReader(fh)] == [3, 3]
    bad = tmp_path / "bad.toml"
    bad.write_text("nn = 3\n")
    assert main(["reproduce", "--config", str(bad), "--quiet"]) == 1


def test_cli_bad_inputs(tmp_path, capsys):
    assert main(["reproduce", "--alphas", "0.2,1.4", "--out", str(tmp_path), "--quiet"]) == 1
    assert "alphas" in capsys.readouterr().err
    assert main(["reproduce", "--rc", "0.9", "--out", str(tmp_path), "--quiet"]) == 1
    assert "rc" in capsys.readouterr().err
    txt = tmp_path / "packing.txt"
    txt.write_text("1 2 3\n")
    assert main(["reproduce", "--packings", str(txt), "--out", str(tmp_path), "--quiet"]) == 1
    assert "GSD" in capsys.readouterr().err
    fake = tmp_path / "fake.gsd"
    fake.write_text("not gsd")
    assert main(["reproduce", "--packings", str(fake), "--out", str(tmp_path), "--quiet"]) == 1
    assert "not a readable GSD" in capsys.readouterr().err


def test_cli_analyses_given_packings(cache, tmp_path):
    files = sorted(str(f) for f in cache.glob("*.gsd"))
    out = tmp_path / "given"
    assert main(["reproduce", "--packings", *files, "--replacements", "1", "--alphas", "0.4,0.5",
                 "--rc", "1.05", "--out", str(out), "--quiet", "--no-rigidity"]) == 0
    meta = json.loads((out / "percolation.json").read_text())
    assert meta["parameters"]["n"] == 300 and meta["parameters"]["n_configs"] == len(files)
    assert meta["packing_files"] == files and not (out / "packings").exists()
    report = (out / "report.md").read_text()
    assert "given file(s)" in report and "the paper's protocol (" not in report
    assert all(f in report for f in files)


def test_cli_refuses_given_packings_of_other_types_or_sizes(cache, tmp_path, capsys):
    """The study coats grains itself: a packing with a third type is refused naming the file
    and its types (not silently mangled), and so are packings of different N."""
    from gelgrain.io.gsd import read_packing, write_packing

    files = sorted(cache.glob("*.gsd"))
    p = read_packing(files[0])
    three = tmp_path / "three.gsd"
    write_packing(three, p.replace(typeid=np.arange(p.n) % 3,
                                   types=("uncoated", "coated", "glass")))
    out = tmp_path / "o"
    assert main(["reproduce", "--packings", str(three), "--alphas", "0.4,0.5", "--out",
                 str(out), "--quiet", "--no-rigidity"]) == 1
    err = capsys.readouterr().err
    assert "three.gsd" in err and "glass" in err and not out.exists()
    small = tmp_path / "small.gsd"
    keep = np.arange(p.n) < p.n - 10
    write_packing(small, p.replace(positions=p.positions[keep], diameters=p.diameters[keep],
                                   typeid=p.typeid[keep], images=p.images[keep]))
    assert main(["reproduce", "--packings", str(files[0]), str(small), "--alphas", "0.4,0.5",
                 "--out", str(out), "--quiet", "--no-rigidity"]) == 1
    err = capsys.readouterr().err
    assert "small.gsd" in err and "one N" in err and not out.exists()


def test_configurations_through_the_sweep_layer_match_in_process(cache, tmp_path):
    """`--workers 0` runs the configuration tasks through gelgrain.sweep (resumable store):
    same table as the plain run; a re-run skips the finished tasks."""
    argv = ["reproduce", "--n", "300", "--configs", "1", "--replacements", "2",
            "--alphas", "0.2:0.6:0.2", "--rc", "1.05", "--seed", "4", "--quiet",
            "--no-rigidity"]  # with the rigidity study: test_reproduce_rigidity.py
    plain, swept = tmp_path / "plain", tmp_path / "swept"
    for out in (plain, swept):
        _seed_cache(cache, out)
    assert main([*argv, "--out", str(plain)]) == 0
    assert main([*argv, "--out", str(swept), "--workers", "0"]) == 0
    assert (plain / "percolation.csv").read_text() == (swept / "percolation.csv").read_text()
    tasks = list((swept / "store" / "tasks").glob("*.json"))
    assert tasks
    mtimes = {f: f.stat().st_mtime_ns for f in tasks}
    assert main([*argv, "--out", str(swept), "--workers", "0"]) == 0
    assert all(f.stat().st_mtime_ns == m for f, m in mtimes.items())
