import json

import gsd.hoomd
import numpy as np
import pytest

from gelgrain import Box, Packing, __version__
from gelgrain.cli import main
from gelgrain.io.gsd import read_packing, write_packing


def test_help_and_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and __version__ in capsys.readouterr().out
    assert main([]) == 0
    assert "pack" in capsys.readouterr().out


def test_errors_print_message_and_exit_1(tmp_path, capsys):
    rc = main(["pack", "--n", "1", "--out", str(tmp_path / "x.gsd")])
    err = capsys.readouterr().err
    assert rc == 1 and err.startswith("Error: ") and "n" in err
    with pytest.raises(ValueError):
        main(["--debug", "pack", "--n", "1", "--out", str(tmp_path / "x.gsd")])


def test_pack_writes_gsd_with_metadata(tmp_path, capsys):
    out = tmp_path / "p.gsd"
    assert main(["pack", "--n", "300", "--seed", "2", "--out", str(out), "--quiet"]) == 0
    assert "phi =" in capsys.readouterr().out
    p = read_packing(out)
    m = p.metadata
    assert p.n == 300 and m["energy"] < 1e-3 and m["seed"] == 2
    assert m["gelgrain_version"] == __version__ and m["parameters"]["phi0"] == 0.645


def test_rigidity_command_on_fully_coated_fcc(tmp_path, capsys):
    """fcc lattice, all grains coated, nearest neighbours at contact: z = 12 everywhere, rigid by
    every criterion, wrapping in 3 directions."""
    a, m = np.sqrt(2.0), 3
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)])
    pos = ((cells[:, None, :] + base[None]).reshape(-1, 3) * a) - m * a / 2 + 0.01
    pk = Packing(Box.cube(m * a), pos, np.ones(len(pos)), typeid=np.ones(len(pos), int))
    f = tmp_path / "fcc.gsd"
    write_packing(f, pk)
    assert main(["rigidity", str(f)]) == 0
    summary = json.loads((tmp_path / "fcc_rigidity.json").read_text())
    for kind in ("proxy", "central", "frictional"):
        assert summary[kind]["beta_r"] == pytest.approx(1.0)
    assert summary["central"]["wrap_dimension"] == 3
    with gsd.hoomd.open(tmp_path / "fcc_rigidity.gsd") as t:
        assert np.all(t[0].log["particles/rigid_central_id"] >= 0)
    none = tmp_path / "plain.gsd"
    write_packing(none, pk.replace(typeid=np.zeros(len(pos), int)))
    assert main(["rigidity", str(none)]) == 1
    assert "no coated grains" in capsys.readouterr().err


def test_every_command_parses_and_has_help(capsys):
    """Each command's parser builds beside the options every command gets (--threads): a
    command that declared one of those itself would break the whole CLI."""
    from gelgrain.cli import COMMANDS

    for name in COMMANDS:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0, name
        assert "--threads" in capsys.readouterr().out, name
