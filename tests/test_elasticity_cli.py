"""``gelgrain elasticity`` when CG does not converge or no modulus exists: one clear line, the
direct solver as the fallback, strict JSON, a non-zero exit when nothing valid is left."""

import json

import numpy as np
import pytest

import gelgrain.analysis.elasticity as elmod
from gelgrain import Box, Packing
from gelgrain.cli import main
from gelgrain.io.gsd import write_packing


def _fcc(m=2, coated=True):
    a = np.sqrt(2.0)
    base = np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
    cells = np.array([[i, j, k] for i in range(m) for j in range(m) for k in range(m)])
    pos = (cells[:, None, :] + base[None]).reshape(-1, 3) * a - m * a / 2 + 0.01
    n = len(pos)
    return Packing(Box.cube(m * a), pos, np.ones(n), typeid=np.full(n, int(coated)))


def test_cg_failure_is_one_line_and_falls_back_to_direct(tmp_path, capsys, monkeypatch):
    src = tmp_path / "fcc.gsd"
    write_packing(src, _fcc(3))
    argv = ["elasticity", str(src), "--mode", "network", "--bonds", "contacts", "--rc", "1.01"]
    assert main([*argv, "--solver", "direct", "--out", str(tmp_path / "d.json")]) == 0
    want = json.loads((tmp_path / "d.json").read_text())
    real = elmod._block_pcg

    def stuck(a, b, blocks, tol, maxiter):
        x, its, conv = real(a, b, blocks, tol, 2)  # two iterations: far from converged
        return x, its, np.zeros_like(conv)

    monkeypatch.setattr(elmod, "_block_pcg", stuck)
    capsys.readouterr()
    with _no_warnings():
        assert main([*argv, "--out", str(tmp_path / "cg.json")]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "CG did not converge" in lines[0] and "direct" in lines[0], err
    assert "Warning" not in err
    got = json.loads((tmp_path / "cg.json").read_text())
    assert got["shear_modulus"] == pytest.approx(want["shear_modulus"], rel=1e-9)
    assert got["cg_not_converged"] and got["solver"] == "direct"


def test_floppy_network_writes_null_poisson_ratio(tmp_path, capsys):
    """Coated bonds on a packing without coated grains: K = G = 0, nu = 0/0 undefined."""
    src = tmp_path / "f.gsd"
    write_packing(src, _fcc(2, coated=False))
    out = tmp_path / "f.json"
    rc = main(["elasticity", str(src), "--mode", "network", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 0 and "Poisson's ratio undefined" in err
    data = json.loads(out.read_text())  # strict JSON: no NaN
    assert data["poisson_ratio"] is None and data["shear_modulus"] == 0.0


class _no_warnings:
    def __enter__(self):
        import warnings

        self._cm = warnings.catch_warnings(record=True)
        self.log = self._cm.__enter__()
        warnings.simplefilter("always")
        return self

    def __exit__(self, *exc):
        self._cm.__exit__(*exc)
        assert not self.log, [str(w.message) for w in self.log]
