"""Output files get the permissions ``open`` gives (0o666 less the umask), whatever the writer."""

import os
import stat

import matplotlib.pyplot as plt
import pytest

from gelgrain import sweep
from gelgrain.cli import main
from gelgrain.io.atomic import atomic_write, current_umask
from gelgrain.io.gsd import write_packing
from gelgrain.io.lammps import export_lammps
from gelgrain.plot import save

from .conftest import make_random


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture(params=[0o022, 0o077, 0o002])
def umask(request):
    old = os.umask(request.param)
    try:
        yield request.param
    finally:
        os.umask(old)


def _task(x, seed):
    return {"y": 2 * x}


def test_current_umask_reads_without_changing(umask):
    assert current_umask() == umask
    assert current_umask() == umask


def test_every_writer_gives_the_umask_mode(tmp_path, umask):
    want = 0o666 & ~umask
    # what a plain open() gives, the reference
    ref = tmp_path / "ref.txt"
    with open(ref, "w") as fh:
        fh.write("x")
    assert _mode(ref) == want
    pk = make_random(n=60, frac_coated=1.0)
    files = []
    write_packing(tmp_path / "p.gsd", pk)                                     # GSD
    files.append(tmp_path / "p.gsd")
    fig, ax = plt.subplots()
    save(ax, tmp_path / "f.png")                                              # PNG
    plt.close(fig)
    files.append(tmp_path / "f.png")
    with atomic_write(tmp_path / "t.csv") as tmp, open(tmp, "w") as fh:       # CSV/JSON text
        fh.write("a,b\n1,2\n")
    files.append(tmp_path / "t.csv")
    files += list(export_lammps(pk, tmp_path / "lmp").values())               # LAMMPS deck
    ck = sweep.Checkpoint(tmp_path / "ck.gsd", every=1)                       # checkpoint
    ck.save(3, pk, {"t": 1.0})
    files.append(tmp_path / "ck.gsd")
    store = tmp_path / "store"                                                # store files
    res = sweep.run(_task, sweep.Grid({"x": [1, 2]}), store=store, client=False, progress=False)
    assert res.ok
    files += [p for p in store.rglob("*") if p.is_file()]
    assert main(["rigidity", str(tmp_path / "p.gsd"), "--kinds", "proxy"]) == 0  # CLI GSD+JSON
    files += [tmp_path / "p_rigidity.gsd", tmp_path / "p_rigidity.json"]
    assert len(files) > 8
    bad = {str(p.relative_to(tmp_path)): oct(_mode(p)) for p in files if _mode(p) != want}
    assert not bad, f"expected {oct(want)}"


def test_replacing_a_file_keeps_its_mode(tmp_path, umask):
    """As ``open(path, "w")`` on an existing file: its permissions are kept."""
    p = tmp_path / "p.gsd"
    write_packing(p, make_random(n=30))
    os.chmod(p, 0o640)
    write_packing(p, make_random(n=30, seed=1))
    assert _mode(p) == 0o640
