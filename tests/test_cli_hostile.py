"""Hostile command lines: output paths checked before any work, inputs never overwritten, values
that mean nothing refused with the option named, nothing left behind by a refused command."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gelgrain import Box, Packing
from gelgrain.cli import main
from gelgrain.io.gsd import read_packing, write_packing
from gelgrain.labdata.synthetic import make_dataset
from gelgrain.sweep.store import ResultStore, StoreError

from .conftest import make_random


def _files(folder) -> set:
    return {p.relative_to(folder) for p in Path(folder).rglob("*")}


def _fails(argv, capsys, *needles):
    """Run the CLI in process; expect exit 1, one ``Error:`` line naming every needle."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 1, err
    assert err.startswith("Error: ") and "Traceback" not in err, err
    for s in needles:
        assert s in err, (s, err)
    return err


@pytest.fixture
def work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pk = make_random(n=80, frac_coated=0.6)
    write_packing(tmp_path / "c.gsd", pk)
    (tmp_path / "d").mkdir()
    (tmp_path / "f").write_text("a plain file\n")
    return tmp_path


# --------------------------------------------------------------------------- output paths

@pytest.mark.parametrize("out, needle", [
    ("d", "'d' is a folder"),
    ("", "--out: got ''"),
    ("f/x.gsd", "'f/x.gsd' lies below"),
    ("/proc/x.gsd", "'/proc/x.gsd'"),
])
def test_bad_output_paths_fail_before_any_work(work, capsys, out, needle):
    before = _files(work)
    t0 = time.perf_counter()
    # 20000 grains would take many seconds: the path check comes first
    _fails(["pack", "--n", "20000", "--out", out, "--quiet"], capsys, "--out", needle)
    assert time.perf_counter() - t0 < 5.0
    assert _files(work) == before


def test_unwritable_folder_is_named(work, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes into a read-only folder")
    ro = work / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        _fails(["pack", "--out", str(ro / "x.gsd")], capsys, "--out", "no permission")
    finally:
        ro.chmod(0o755)


def test_an_input_is_never_overwritten(work, capsys):
    src = (work / "c.gsd").read_bytes()
    _fails(["rigidity", "c.gsd", "--out", "c.gsd"], capsys, "--out", "input", "c.gsd")
    _fails(["rigidity", "c.gsd", "--out", str(work / "c.gsd")], capsys, "input")
    os.symlink(work / "c.gsd", work / "link.gsd")
    _fails(["rigidity", "c.gsd", "--out", "link.gsd"], capsys, "input")
    _fails(["elasticity", "c.gsd", "--out", "c.gsd"], capsys, "--out", "input")
    # the JSON summary beside the output may not land on the input either
    write_packing(work / "in.json", read_packing("c.gsd"))
    src2 = (work / "in.json").read_bytes()
    _fails(["rigidity", "in.json", "--out", "in.gsd", "--kinds", "proxy"], capsys, "--out",
           "'in.json'")
    assert (work / "c.gsd").read_bytes() == src and (work / "in.json").read_bytes() == src2
    assert not (work / "in.gsd").exists()


def test_replacing_an_existing_output_says_so(work, capsys):
    assert main(["rigidity", "c.gsd", "--kinds", "proxy"]) == 0
    assert "replacing" not in capsys.readouterr().err
    assert main(["rigidity", "c.gsd", "--kinds", "proxy"]) == 0
    err = capsys.readouterr().err
    assert "replacing existing c_rigidity.gsd" in err and "c_rigidity.json" in err
    # a folder of outputs: one line naming its main file
    assert main(["export-lammps", "c.gsd", "lmp"]) == 0
    assert "replacing" not in capsys.readouterr().err
    assert main(["export-lammps", "c.gsd", "lmp"]) == 0
    assert "replacing existing lmp/packing.data and the other outputs in lmp" in \
        capsys.readouterr().err


def test_reproduce_refusals_leave_no_output_folder(work, capsys):
    (work / "bad.gsd").write_text("not gsd")
    for argv, needle in [(["--workers", "-1"], "--workers"),
                         (["--packings", "bad.gsd"], "bad.gsd"),
                         (["--packings", "d"], "'d'"),
                         (["--threshold", "100"], "--threshold")]:
        _fails(["reproduce", "--out", "r", "--quiet", *argv], capsys, needle)
        assert not (work / "r").exists()


def test_sweep_refusals_leave_no_store(work, capsys):
    (work / "grid.json").write_text('{"x": [1, 2,]}')
    _fails(["sweep", "math:hypot", "grid.json", "st"], capsys, "grid.json", "not valid JSON")
    (work / "grid.json").write_text('{"x": [1, 2]}')
    _fails(["sweep", "math:hypot", "grid.json", "st", "--workers", "-2"], capsys, "--workers")
    _fails(["sweep", "math:hypot", "nogrid.json", "st"], capsys, "nogrid.json")
    _fails(["sweep", "math:hypot", "grid.json", "st", "--seed", "-1"], capsys, "--seed")
    _fails(["sweep", "nomodule_xyz:f", "grid.json", "st"], capsys, "nomodule_xyz")
    _fails(["sweep", "math:nofunction", "grid.json", "st"], capsys, "nofunction")
    (work / "grid.json").write_text('{"x": []}')
    _fails(["sweep", "math:hypot", "grid.json", "st"], capsys, "grid.json", "empty")
    assert not (work / "st").exists()


def test_store_lock_leaves_no_file_and_dies_with_its_process(tmp_path):
    root = tmp_path / "store"
    with ResultStore(root):
        assert not any(p.name == ".lock" for p in root.rglob("*"))
        with pytest.raises(StoreError, match="in use"):
            ResultStore(root)
    code = (f"from gelgrain.sweep.store import ResultStore; import time; "
            f"s = ResultStore({str(root)!r}); print('locked', flush=True); time.sleep(60)")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(StoreError):
            ResultStore(root)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stdout.close()
    with ResultStore(root):  # the kernel released the lock
        pass
    assert not any(p.name.startswith(".") for p in root.rglob("*"))


# --------------------------------------------------------------------------- the lab command

@pytest.fixture(scope="module")
def lab_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("labdata")
    info = make_dataset(root / "data", alphas=(0.4, 0.6, 1.0), speeds=(0.01, 0.1, 1.0, 2.0),
                        n_trials=1, n_samples=200, seed=5)
    return root / "data", info["manifest"]


@pytest.mark.parametrize("extra, needles", [
    (["--p-value", "2"], ["--p-value", "2", "(0, 1)"]),
    (["--p-value", "0"], ["--p-value"]),
    (["--max-strain", "-1"], ["--max-strain", "-1"]),
    (["--grain-size", "-0.2"], ["--grain-size", "-0.2"]),
    (["--resolution", "0"], ["--resolution"]),
    (["--density-coated", "-2"], ["--density-coated"]),
    (["--simulation", "missing.csv"], ["--simulation", "missing.csv"]),
    (["--simulation", "SIMBAD"], ["--simulation", "'alpha' and 'E'"]),
    (["--simulation", "SIM", "--overlay-speed", "5"], ["--overlay-speed", "5", "0.01"]),
    (["--overlay-speed", "0.1"], ["--overlay-speed", "--simulation"]),
])
def test_lab_refusals_write_nothing(lab_data, tmp_path, capsys, extra, needles):
    folder, manifest = lab_data
    (tmp_path / "sim.csv").write_text("alpha,E\n0.4,1\n0.6,2\n1.0,3\n")
    (tmp_path / "simbad.csv").write_text("a,b\n1,2\n")
    extra = [{"SIM": str(tmp_path / "sim.csv"), "SIMBAD": str(tmp_path / "simbad.csv")}.get(
        a, a) for a in extra]
    out = tmp_path / "out"
    _fails(["labdata", str(folder), "--manifest", str(manifest), "--out", str(out), "--quiet",
            "--no-figures", *extra], capsys, *needles)
    assert not out.exists()


# --------------------------------------------------------------------------- values

@pytest.mark.parametrize("argv, needles", [
    (["pack", "--n", "2"], ["n: got 2", "more grains"]),
    (["pack", "--seed", "-1"], ["--seed", "-1"]),
    (["pack", "--phi0", "1.5"], ["--phi0"]),
    (["pack", "--checkpoint-every", "0"], ["--checkpoint-every"]),
    (["elasticity", "c.gsd", "--mode", "network", "--stiffness", "0"], ["--stiffness", "0"]),
    (["elasticity", "d"], ["'d' is a folder"]),
    (["rigidity", "d"], ["'d' is a folder"]),
    (["rigidity", "nothere.gsd"], ["nothere.gsd", "does not exist"]),
    (["rigidity", "f"], ["f: not a readable GSD"]),
    (["rigidity", "c.gsd", "--threshold", "100"], ["--threshold", "100"]),
    (["rigidity", "c.gsd", "--threshold", "0"], ["--threshold"]),
    (["rigidity", "c.gsd", "--kinds", "proxy,bogus"], ["--kinds", "bogus"]),
    (["rigidity", "c.gsd", "--rc", "0.5"], ["--rc"]),
    (["rigidity", "c.gsd", "--out", "r.json"], ["--out", "'r.json'", "GSD file name"]),
    (["rigidity", "flat.gsd"], ["flat.gsd", "2D boxes are not supported"]),
    (["reproduce", "--threshold", "100"], ["--threshold", "100"]),
    (["reproduce", "--alphas", "0.5:0.5:0.1"], ["--alphas", "at least 2"]),
    (["reproduce", "--alphas", "0.5"], ["--alphas", "at least 2"]),
    (["reproduce", "--alphas", "abc"], ["--alphas", "'abc'"]),
    (["reproduce", "--alphas", "0.2,1.5"], ["--alphas", "1.5"]),
    (["reproduce", "--rigidity-alphas", "x"], ["--rigidity-alphas"]),
    (["reproduce", "--seed", "-1"], ["--seed", "-1"]),
    (["reproduce", "--configs", "0"], ["--configs"]),
    (["reproduce", "--n", "3"], ["--n", "3"]),
    (["reproduce", "--rc", "0.9"], ["--rc", "0.9"]),
    (["slump", "--checkpoint", "0"], ["--checkpoint", "0"]),
    (["slump", "--duration", "0"], ["--duration"]),
    (["slump", "--seed", "-1"], ["--seed"]),
    (["slump", "--workers", "-1"], ["--workers"]),
    (["slump", "--bulk", "d"], ["--bulk", "'d'"]),
    (["compress", "--max-strain", "-1"], ["--max-strain"]),
    (["rate", "--speeds", "1e-3,1e-4"], ["--speeds", "at least 4"]),
    (["rate", "--speeds", "1e-3,1e-3,1e-3,1e-3"], ["--speeds", "1 distinct"]),
    (["export-lammps", "c.gsd", "f"], ["DIRECTORY", "'f' is a file"]),
    (["export-lammps", "c.gsd", "l", "--maxiter", "0"], ["--maxiter"]),
    (["export-lammps", "c.gsd", "l", "--ftol", "-1"], ["--ftol", "-1"]),
    (["export-lammps", "c.gsd", "l", "--skin", "0"], ["--skin"]),
    (["slump", "--mixture", "nothere.toml"], ["--mixture", "nothere.toml"]),
    (["reproduce", "--mixture", "bogus"], ["--mixture", "bogus"]),
    (["reproduce", "--rigidity-alphas", "0.33"], ["--rigidity-alphas", "0.33"]),
    (["slump", "--dt", "0"], ["--dt"]),
    (["slump", "--gravity", "-1"], ["--gravity"]),
    (["slump", "--gravity", "0"], ["--gravity", "slump test"]),
    (["slump", "--k-att", "0"], ["--k-att", "slump test"]),
    (["slump", "--rc", "1"], ["--rc", "slump test"]),
    (["shear", "--rc", "0.9"], ["--rc", "0.9"]),
    (["compress", "--tau", "0"], ["--tau"]),
    (["compress", "--k-wall", "0"], ["--k-wall"]),
    (["shear", "--k-att", "0"], ["--k-att", "--gravity"]),
    (["rate", "--rc", "1"], ["--rc", "--gravity"]),
    (["export-lammps", "d", "lmp"], ["'d' is a folder"]),
])
def test_meaningless_values_are_refused(work, capsys, argv, needles):
    flat = Packing(Box(5.0, 5.0, 1.0), np.zeros((1, 3)), np.ones(1))
    write_packing(work / "flat.gsd", flat)
    import gsd.hoomd

    with gsd.hoomd.open(work / "flat.gsd", "r") as f:
        fr = f[0]
    fr.configuration.box = np.array([5.0, 5.0, 0.0, 0, 0, 0], np.float32)
    fr.configuration.dimensions = 2
    fr.log = {}
    with gsd.hoomd.open(work / "flat.gsd", "w") as f:
        f.append(fr)
    before = _files(work)
    out = ["--out", "o"] if argv[0] in ("slump", "compress", "rate", "reproduce", "pack") else []
    _fails([*argv, *out], capsys, *needles)
    assert _files(work) == before


def test_lab_reads_recordings_from_the_data_folder_only(lab_data, tmp_path, capsys):
    folder, manifest = lab_data
    secret = tmp_path / "secret.txt"
    secret.write_text("top-secret-content\n")
    text = Path(manifest).read_text()
    first = text.split('name = "')[1].split('"')[0]
    for bad in (str(secret), f"../{tmp_path.name}/secret.txt", "/etc/hostname"):
        m = tmp_path / "m.toml"
        m.write_text(text.replace(f'name = "{first}"', f'name = "{bad}"', 1))
        out = tmp_path / "out"
        err = _fails(["labdata", str(folder), "--manifest", str(m), "--out", str(out), "--quiet",
                      "--no-figures"], capsys, "outside the data folder", bad)
        assert "top-secret" not in err and not out.exists()
    # allowed explicitly, the file is read (and fails as a recording, naming it)
    m.write_text(text.replace(f'name = "{first}"', f'name = "{secret}"', 1))
    err = _fails(["labdata", str(folder), "--manifest", str(m), "--out", str(tmp_path / "o2"),
                  "--quiet", "--no-figures", "--allow-folder", str(tmp_path)], capsys,
                 "secret.txt")
    assert "outside" not in err


# --------------------------------------------------------------------------- --threads

@pytest.mark.parametrize("command", ["pack", "coat", "rigidity", "reproduce", "labdata", "sweep",
                                     "elasticity", "slump", "compress", "shear", "rate",
                                     "export-lammps", "experiment"])
def test_threads_option_on_every_command(tmp_path, monkeypatch, capsys, command):
    import importlib

    monkeypatch.chdir(tmp_path)  # the default --out "." gets the run's log

    import numba

    mod = importlib.import_module(f"gelgrain.cli.{command.replace('-', '_')}")
    seen = []
    monkeypatch.setattr(mod, "run", lambda args: seen.append(numba.get_num_threads()) or 0)
    positional = {"rigidity": ["x.gsd"], "coat": ["x.gsd", "--alpha", "0.5"], "labdata": ["d"],
                  "sweep": ["m:f", "g.json", "s"], "elasticity": ["x.gsd"],
                  "export-lammps": ["x.gsd", "d"]}.get(command, [])
    before = numba.get_num_threads()
    assert main([command, *positional, "--threads", "1"]) == 0
    assert seen == [1] and numba.get_num_threads() == before  # restored afterwards
    top = numba.config.NUMBA_NUM_THREADS
    for bad in ("0", str(top + 1)):
        _fails([command, *positional, "--threads", bad], capsys, "--threads", bad)


# --------------------------------------------------------------------------- gelgrain coat

def test_coat_then_rigidity(work, capsys):
    plain = make_random(n=80, frac_coated=0.0)
    write_packing(work / "plain.gsd", plain)
    err = _fails(["rigidity", "plain.gsd"], capsys, "no coated grains")
    assert "gelgrain coat plain.gsd --alpha" in err
    assert main(["coat", "plain.gsd", "--alpha", "0.5", "--seed", "3"]) == 0
    assert "40 of 80 grains coated" in capsys.readouterr().out
    coated = read_packing(work / "plain_alpha0.5.gsd")
    assert coated.coated.sum() == 40
    np.testing.assert_array_equal(coated.positions, plain.positions)
    again = work / "again.gsd"
    assert main(["coat", "plain.gsd", "--alpha", "0.5", "--seed", "3", "--out", str(again)]) == 0
    np.testing.assert_array_equal(read_packing(again).coated, coated.coated)  # same draw
    assert main(["rigidity", "plain_alpha0.5.gsd", "--kinds", "proxy"]) == 0
    src = (work / "plain.gsd").read_bytes()
    for argv, needle in [(["--alpha", "1.5"], "--alpha"), (["--alpha", "0.5", "--seed", "-2"],
                         "--seed"), (["--alpha", "0.5", "--out", "plain.gsd"], "input")]:
        _fails(["coat", "plain.gsd", *argv], capsys, needle)
    assert (work / "plain.gsd").read_bytes() == src


# --------------------------------------------------------------------------- run logs

def _task(x, seed):
    print(f"task x = {x}")
    return {"y": 2 * x}


def test_log_of_the_run_beside_its_outputs(work, capsys):
    assert main(["rigidity", "c.gsd", "--kinds", "proxy", "--threads", "1"]) == 0
    out = capsys.readouterr().out
    log = (work / "c_rigidity.gsd.log").read_text()
    assert "# command: gelgrain rigidity c.gsd --kinds proxy --threads 1" in log
    assert "# exit status: 0" in log and "# threads: 1" in log
    assert out.strip().splitlines()[-1] in log  # what the command printed
    (work / "grid.json").write_text('{"x": [1, 2]}')
    assert main(["sweep", "tests.test_cli_hostile:_task", "grid.json", "st", "--serial",
                 "--quiet"]) == 0
    assert "# command: gelgrain sweep" in (work / "st" / "gelgrain-sweep.log").read_text()


def test_no_log_from_a_refused_command(work, capsys):
    (work / "out").mkdir()
    _fails(["slump", "--checkpoint", "0", "--out", "out"], capsys, "--checkpoint")
    _fails(["rigidity", "c.gsd", "--threshold", "0"], capsys, "--threshold")
    assert not list(work.rglob("*.log"))
