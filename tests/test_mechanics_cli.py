"""Simulated laboratory tests end to end: the CLI commands (CSV, PNG, GSD), fractions and
mixtures, checkpoints that resume bit for bit, and the sweep path against the in-process path."""

import math
import subprocess
import sys

import numpy as np
import pytest

from gelgrain.cli import main
from gelgrain.io.gsd import read_packing, write_packing
from gelgrain.io.tables import read_csv
from gelgrain.mechanics import MechanicsParams, compress, make_sample, slump
from gelgrain.mixture import get_mixture, preset
from gelgrain.protocols import paper_protocol
from gelgrain.studies.mechanical_tests import alpha_columns, bulk_packing, coated_sample

PNG = b"\x89PNG\r\n\x1a\n"

def n_frames(path):
    import gsd.hoomd

    with gsd.hoomd.open(str(path), "r") as f:
        return len(f)


def is_png(path):
    return path.read_bytes()[:8] == PNG


@pytest.fixture(scope="module")
def bulk():
    return paper_protocol(200, seed=5)


@pytest.fixture(scope="module")
def bulk_file(bulk, tmp_path_factory):
    p = tmp_path_factory.mktemp("bulk") / "bulk.gsd"
    write_packing(p, bulk)
    return p


def test_shear_cli_end_to_end(tmp_path, bulk_file):
    """Shear of a block to 0.15: tables, figure, trajectory; a fully coated block keeps one
    cluster of (nearly) all its grains (the paper's slab deforms without cracking) and loses only a
    fraction of its bonds, while alpha = 0.3 has no sample-wide coated cluster."""
    rc = main(["shear", "--n", "120", "--alphas", "0.3,1.0", "--rate", "1e-3", "--bulk",
               str(bulk_file), "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    hdr, rows = read_csv(tmp_path / "shear.csv")
    assert hdr["command"] == "gelgrain shear" and hdr["fraction"] == "number"
    assert hdr["gelgrain_version"]
    assert {"alpha_number", "n_coated", "failed", "bonds_lost", "beta_initial",
            "beta_final"} <= set(rows[0])
    lo, hi = rows
    n = int(hi["n"])
    assert int(lo["n_coated"]) == round(0.3 * n) and int(hi["n_coated"]) == n
    assert float(hi["beta_initial"]) > 0.95 and hi["failed"] == "False"
    assert float(hi["beta_final"]) > 0.9
    assert 0.0 < float(hi["bonds_lost"]) < 0.5
    assert float(lo["beta_initial"]) < 0.9
    _, curves = read_csv(tmp_path / "shear_curves.csv")
    s = [float(c["strain"]) for c in curves if float(c["alpha_number"]) == 1.0]
    assert s[0] == 0.0 and s[-1] == pytest.approx(0.15, rel=1e-6)
    assert is_png(tmp_path / "shear.png")
    traj = tmp_path / "shear_alpha1.gsd"
    assert n_frames(traj) == len(s)
    last = read_packing(traj)
    assert last.metadata["strain"] == pytest.approx(0.15, rel=1e-6)
    assert last.coated.all()


@pytest.mark.filterwarnings("error::scipy.optimize.OptimizeWarning")
def test_rate_cli_bond_lifetime(tmp_path, bulk_file):
    """Rate test over two decades under gravity: with a finite bond lifetime (acting from the
    start of the loading) the slow compression outlasts the bonds and the sample gives way
    (no modulus, or a much softer one) while the fast one is nearly as stiff as with
    permanent bonds (the bonds outlast it): E rises across v ~ <d> / tau; with permanent
    bonds E is finite at every speed. Tables give E1/E2 per speed and the v_t fit for both
    lifetimes."""
    rc = main(["rate", "--n", "120", "--alphas", "1.0", "--speeds", "1e-4,3e-4,1e-3,1e-2",
               "--bond-tau", "30", "--max-strain", "0.04", "--bulk",
               str(bulk_file), "--out", str(tmp_path), "--quiet"])
    assert rc == 0
    hdr, rows = read_csv(tmp_path / "rate.csv")
    assert hdr["bond_tau"] == 30.0 and hdr["speeds"] == [1e-4, 3e-4, 1e-3, 1e-2]
    E = {(r["tau"], float(r["v"])): float(r["E"]) for r in rows}
    assert len(E) == 8
    assert all(math.isfinite(E[("inf", v)]) for v in (1e-4, 3e-4, 1e-3, 1e-2))
    slow = E[("30", 1e-4)]
    assert not math.isfinite(slow) or slow < 0.3 * E[("inf", 1e-4)]  # outlasts the bonds
    assert E[("30", 1e-2)] > 0.7 * E[("inf", 1e-2)]  # the bonds outlast the loading
    assert all(math.isfinite(float(r["inertial_number"])) for r in rows)
    _, br = read_csv(tmp_path / "rate_branches.csv")
    assert {"tau", "v", "E2", "v_t", "v_t_in_range", "tau_est", "tau_est_over_tau",
            "tau_est_window"} <= set(br[0])
    assert len(br) == 8
    assert {b["tau"] for b in br} == {"inf", "30"}
    # drag diagnostic: the log-log slope of E2(v) is the NumPy gradient of the table
    e2 = [float(b["E2"]) for b in br if b["tau"] == "inf"]
    v = [float(b["v"]) for b in br if b["tau"] == "inf"]
    sl = [float(b["dlogE2_dlogv"]) for b in br if b["tau"] == "inf"]
    with np.errstate(invalid="ignore"):
        ref = np.gradient(np.log(e2), np.log(v))
    assert sl == pytest.approx(list(ref), rel=1e-9, nan_ok=True)
    assert is_png(tmp_path / "rate.png")


def test_mass_fraction_equal_sizes_replacement(bulk):
    """A mass fraction is converted with Mixture.convert: an equal-size mixture with the two
    sands' densities has round(x N) coated grains, x = convert(w, mass, number)."""
    g = {"kind": "gaussian", "mean": 1.0, "cv": 0.2}
    mix = get_mixture({"name": "dens", "uncoated": {"density": 2.62, "sizes": g},
                       "coated": {"density": 2.26, "sizes": g}})
    opts = {"test": "compress", "n": 120, "shape": "cylinder", "seed": 3, "bulk": None,
            "params": {}, "mixture": mix.to_dict(), "fraction": "mass", "out": "unused"}
    x = mix.convert(0.6, "mass", "number")
    assert x == pytest.approx(0.6 * 2.62 / (0.6 * 2.62 + 0.4 * 2.26))
    s0 = make_sample(120, "cylinder", 0.0, seed=3, bulk=bulk)
    cols = alpha_columns(0.6, "mass", mix, s0.packing)
    assert cols["alpha_mass"] == 0.6 and cols["alpha_number"] == pytest.approx(x)
    s1 = make_sample(120, "cylinder", x, seed=3, bulk=bulk)
    assert int(s1.packing.coated.sum()) == round(x * s1.n)
    assert alpha_columns(0.6, "mass", mix, s1.packing)["n_coated"] == round(x * s1.n)
    # realised mass fraction of the sample's grains: sum rho d^3 over coated / all
    d, c = s1.packing.diameters, s1.packing.coated
    m = np.where(c, 2.26, 2.62) * d**3
    assert alpha_columns(0.6, "mass", mix, s1.packing)["realised_mass"] == pytest.approx(
        m[c].sum() / m.sum())
    with pytest.raises(ValueError, match="alpha"):
        alpha_columns(1.5, "mass", mix, s1.packing)
    del opts


def test_experiment_mixture_species_drawn(tmp_path):
    """--mixture experiment: species drawn before packing, the carved sample's coated number
    fraction follows Mixture.convert (binomial tolerance) and the coated grains are smaller."""
    opts = {"test": "compress", "n": 150, "shape": "cylinder", "seed": 2, "bulk": None,
            "params": {}, "mixture": "experiment", "fraction": "mass", "out": str(tmp_path)}
    s, cols = coated_sample(opts, 0.6)
    x = preset("experiment").convert(0.6, "mass", "number")
    assert cols["alpha_number"] == pytest.approx(x) and cols["alpha_mass"] == 0.6
    k = int(s.packing.coated.sum())
    assert cols["n_coated"] == k
    assert abs(k / s.n - x) < 4 * math.sqrt(x * (1 - x) / s.n)
    d = s.packing.diameters
    assert d[s.packing.coated].mean() < d[~s.packing.coated].mean()
    assert list((tmp_path / "bulk").glob("*.gsd"))  # cached for the other tasks
    s2, cols2 = coated_sample(opts, 0.6)  # from the cache: identical
    assert np.array_equal(s2.packing.positions, s.packing.positions) and cols2 == cols


def test_bulk_cache_keyed_by_every_parameter(tmp_path):
    """The bulk cache of the simulated tests: the same parameters hit it (one file, the same
    bits), a changed protocol parameter misses it (a second file, made with that parameter),
    and a file under the expected name whose metadata records other parameters is remade."""
    opts = {"test": "compress", "n": 120, "shape": "cylinder", "seed": 4, "bulk": None,
            "params": {}, "mixture": "equal", "fraction": "number", "out": str(tmp_path)}
    mix = get_mixture("equal")
    a, reused = bulk_packing(opts, 0.5, mix)
    assert not reused
    (first,) = (tmp_path / "bulk").glob("*.gsd")
    b, reused = bulk_packing(opts, 0.7, mix)  # equal sizes: one bulk for every alpha
    assert reused and np.array_equal(a.positions, b.positions)
    other = {**opts, "protocol": {"phi0": 0.62}}
    c, reused = bulk_packing(other, 0.5, mix)
    assert not reused
    files = sorted((tmp_path / "bulk").glob("*.gsd"))
    assert len(files) == 2
    assert c.metadata["parameters"]["phi0"] == 0.62
    assert a.metadata["parameters"]["phi0"] == pytest.approx(0.645)
    assert not np.array_equal(a.positions, c.positions)
    assert bulk_packing(other, 0.5, mix)[1]  # and the new one is reused in turn
    # the first file overwritten by a bulk of other settings: its metadata does not match
    (second,) = [f for f in files if f != first]
    first.write_bytes(second.read_bytes())
    with pytest.warns(UserWarning, match="does not match"):
        d, reused = bulk_packing(opts, 0.5, mix)
    assert not reused and np.array_equal(d.positions, a.positions)
    with pytest.raises(ValueError, match="protocol"):
        bulk_packing({**opts, "protocol": {"shrink": 0.01}}, 0.5, mix)


def test_slump_cli_mass_fraction_toml(tmp_path, bulk_file):
    """gelgrain slump --mixture FILE.toml --fraction mass: every table names its alpha
    basis, gives the number fraction and round(x N) coated grains."""
    toml = tmp_path / "dens.toml"
    toml.write_text('name = "dens"\n[uncoated]\ndensity = 2.62\nsizes = {kind = "gaussian", '
                    'mean = 1.0, cv = 0.2}\n[coated]\ndensity = 2.26\nsizes = {kind = '
                    '"gaussian", mean = 1.0, cv = 0.2}\n')
    out = tmp_path / "out"
    rc = main(["slump", "--n", "120", "--alphas", "0.5", "--fraction", "mass", "--mixture",
               str(toml), "--duration", "0.3", "--bulk", str(bulk_file), "--out", str(out),
               "--quiet"])
    assert rc == 0
    hdr, rows = read_csv(out / "slump.csv")
    assert hdr["fraction"] == "mass" and hdr["mixture"] == "dens"
    assert "alpha_mass" in hdr["alpha_columns"]
    x = get_mixture(str(toml)).convert(0.5, "mass", "number")
    r = rows[0]
    assert float(r["alpha_mass"]) == 0.5 and float(r["alpha_number"]) == pytest.approx(x)
    assert int(r["n_coated"]) == round(x * int(r["n"]))
    assert r["verdict"] in ("keeps shape", "partial", "collapsed")
    _, h = read_csv(out / "slump_heights.csv")
    assert {"alpha_mass", "alpha_number", "time", "height"} <= set(h[0])
    assert is_png(out / "shape_retention.png")
    assert n_frames(out / "slump_alpha0.5.gsd") >= 2


def test_slump_cli_friction_option(tmp_path, bulk_file):
    """--friction scales the repose-calibrated friction: its value is in the tables' header,
    and uncoated grains without friction (--friction 0) flow out lower than with it."""
    ratio = {}
    for f in ("1", "0"):
        out = tmp_path / f"f{f}"
        assert main(["slump", "--n", "120", "--alphas", "0", "--friction", f, "--duration",
                     "20", "--bulk", str(bulk_file), "--out", str(out), "--quiet"]) == 0
        hdr, rows = read_csv(out / "slump.csv")
        assert hdr["params"]["friction"] == float(f)
        assert hdr["params"]["mu"] == 0.5 and hdr["params"]["mu_roll"] == 0.3
        ratio[f] = float(rows[0]["ratio"])
    assert ratio["0"] < ratio["1"] < 1.0


class Stop(Exception):
    pass


def _stopper(at):
    def progress(done, total):
        if done == at:
            raise Stop
    return progress


def test_compress_checkpoint_resume_bit_identical(tmp_path, bulk):
    """A compression interrupted after a checkpoint and resumed gives the uninterrupted
    result bit for bit (records, modulus, bulging, snapshots); with bond lifetimes and
    gravity on, so bond states and the settled state travel through the checkpoint."""
    s = make_sample(120, "cylinder", 0.8, seed=4, bulk=bulk)
    prm = MechanicsParams(tau=200.0, gravity=0.05)
    kw = {"v": 1e-3, "max_strain": 0.05, "settle_steps": 3000, "relax_steps": 1000,
          "n_chunks": 8, "n_records": 80}
    ref = compress(s, prm, **kw)
    ck = tmp_path / "c.ckpt.gsd"
    with pytest.raises(Stop):
        compress(s, prm, checkpoint=ck, checkpoint_every=1, progress=_stopper(5), **kw)
    assert ck.exists()
    calls = []
    r = compress(s, prm, checkpoint=ck, checkpoint_every=1,
                 progress=lambda d, t: calls.append(d), **kw)
    assert calls[0] == 6  # resumed after chunk 5, not started again
    assert not ck.exists()  # removed once finished
    for name in ("strain", "stress", "plate_force", "floor_force", "bulge", "bulge_strain"):
        assert np.array_equal(getattr(r, name), getattr(ref, name)), name
    assert r.E == ref.E and r.H0 == ref.H0 and r.settle_ratio == ref.settle_ratio
    assert len(r.frames) == len(ref.frames)
    for a, b in zip(r.frames, ref.frames, strict=True):
        assert np.array_equal(a.positions, b.positions)


def test_slump_checkpoint_resume_bit_identical(tmp_path, bulk):
    s = make_sample(120, "cylinder", 0.5, seed=4, bulk=bulk, room=3.0)
    prm = MechanicsParams(tau=100.0)
    kw = {"duration": 0.3, "n_records": 6, "relax_steps": 500}
    ref = slump(s, prm, **kw)
    ck = tmp_path / "s.ckpt.gsd"
    with pytest.raises(Stop):
        slump(s, prm, checkpoint=ck, checkpoint_every=1, progress=_stopper(3), **kw)
    calls = []
    r = slump(s, prm, checkpoint=ck, checkpoint_every=1, progress=lambda d, t: calls.append(d),
              **kw)
    assert calls[0] == 4
    assert np.array_equal(r.height, ref.height) and np.array_equal(r.bonds, ref.bonds)
    assert np.array_equal(r.time, ref.time) and r.ratio == ref.ratio
    assert np.array_equal(r.frames[-1].positions, ref.frames[-1].positions)
    with pytest.raises(ValueError, match="not a slump checkpoint"):
        ck2 = tmp_path / "c.ckpt.gsd"
        with pytest.raises(Stop):
            compress(s, MechanicsParams(gravity=0.0), v=1e-3, max_strain=0.03,
                     relax_steps=0, n_chunks=4, checkpoint=ck2, checkpoint_every=1,
                     progress=_stopper(2))
        slump(s, prm, checkpoint=ck2, **kw)


def test_sweep_path_same_table_and_skips(tmp_path, bulk_file):
    """The compress command through gelgrain.sweep (serial, store OUT/store/compress) writes
    the same table as the in-process run; a re-run skips the finished tasks."""
    args = ["compress", "--n", "120", "--alphas", "0.6,1.0", "--v", "2e-3", "--max-strain",
            "0.04", "--gravity", "0", "--bulk", str(bulk_file), "--quiet"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*args, "--out", str(a)]) == 0
    assert main([*args, "--out", str(b), "--workers", "0"]) == 0
    ta, tb = read_csv(a / "compress.csv"), read_csv(b / "compress.csv")
    assert ta == tb
    assert read_csv(a / "compress_curves.csv") == read_csv(b / "compress_curves.csv")
    store = sorted((b / "store" / "compress").rglob("*.json"))
    assert store
    before = {p: p.stat().st_mtime_ns for p in store}
    assert main([*args, "--out", str(b), "--workers", "0"]) == 0
    assert read_csv(b / "compress.csv") == tb
    tasks = [p for p in before if p.name not in ("summary.json",) and "task" in str(p)]
    assert all(p.stat().st_mtime_ns == before[p] for p in tasks)


@pytest.mark.slow
def test_compress_cli_sigkill_resume(tmp_path, bulk_file):
    """gelgrain compress --checkpoint K killed with SIGKILL mid-loading, then run again: the
    table equals an uninterrupted run's and the checkpoint is removed at the end."""
    import os
    import signal
    import time

    args = ["compress", "--n", "120", "--alphas", "0.8", "--v", "2e-5", "--max-strain",
            "0.04", "--bulk", str(bulk_file), "--quiet"]
    ref, out = tmp_path / "ref", tmp_path / "out"
    assert main([*args, "--out", str(ref)]) == 0
    cmd = [sys.executable, "-m", "gelgrain.cli", *args, "--out", str(out), "--checkpoint",
           "2000"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ck = out / "checkpoints"
    t0 = time.time()
    while time.time() - t0 < 120 and proc.poll() is None:
        files = list(ck.glob("*.ckpt.gsd")) if ck.exists() else []
        if files and any(f.stat().st_size > 0 for f in files):
            break  # the first checkpoint is written when the loading starts
        time.sleep(0.05)
    assert proc.poll() is None, "finished before it could be killed: make the run longer"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert list(ck.glob("*.ckpt.gsd")) and not (out / "compress.csv").exists()
    assert main([*args, "--out", str(out), "--checkpoint", "2000"]) == 0
    assert read_csv(out / "compress.csv") == read_csv(ref / "compress.csv")
    assert read_csv(out / "compress_curves.csv") == read_csv(ref / "compress_curves.csv")
    assert not list(ck.glob("*.ckpt.gsd"))


@pytest.mark.slow
def test_sweep_local_cluster_same_table(tmp_path, bulk_file):
    """Two Dask worker processes give the in-process table."""
    args = ["shear", "--n", "120", "--alphas", "0.5,1.0", "--rate", "2e-3", "--bulk",
            str(bulk_file), "--quiet"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert main([*args, "--out", str(a)]) == 0
    assert main([*args, "--out", str(b), "--workers", "2"]) == 0
    assert read_csv(a / "shear.csv") == read_csv(b / "shear.csv")
    assert read_csv(a / "shear_curves.csv") == read_csv(b / "shear_curves.csv")


def test_cli_modules_do_not_import_matplotlib():
    code = ("import sys; import gelgrain.cli.slump, gelgrain.cli.compress, gelgrain.cli.shear, "
            "gelgrain.cli.rate, gelgrain.studies.mechanical_tests, "
            "gelgrain.cli._mechanics_options; "
            "from gelgrain.cli import build_parser; build_parser(); "
            "assert 'matplotlib' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("extra, match", [
    (["--n", "50"], "--n: 50 grains"),
    (["--alphas", "a,b"], "--alphas"),
    (["--alphas", "1.5"], "alpha"),
    (["--v", "-1"], "--v"),
    (["--max-strain", "1.5"], "--max-strain"),
    (["--mixture", "sand"], "mixture"),
    (["--friction", "-1"], "--friction"),
    (["--dt", "-0.1"], "--dt"),
])
def test_cli_bad_input(tmp_path, capsys, extra, match):
    rc = main(["compress", "--n", "120", "--alphas", "0.5", "--out", str(tmp_path), "--quiet",
               *extra])
    assert rc == 1
    assert match in capsys.readouterr().err
    assert not list(tmp_path.glob("*.gsd"))
