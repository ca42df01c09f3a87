"""Property-based tests (hypothesis) of the input validation of the CLI and the lab reader.

Each generated case must end with a non-zero exit and one error line that names the option or
the file, no traceback, and nothing written under the output folder. The CLI runs in process
(``gelgrain.cli.main``) and every case is refused before any work, so the examples stay cheap.
"""

import contextlib
import io
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from gelgrain.cli import main
from gelgrain.labdata.reader import RecordingError, read_recording
from gelgrain.labdata.synthetic import make_dataset

FAST = settings(max_examples=25, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def _run(argv):
    """(exit code, stderr) of an in-process CLI call; argparse's own errors exit 2."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(argv)
        except SystemExit as e:
            rc = e.code
    return rc, err.getvalue()


def _refused(argv, names, out: Path):
    rc, err = _run(argv)
    assert rc not in (0, None), (argv, err)
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert any(n in last for n in names), (names, last)
    assert not out.exists() or not any(out.iterdir()), list(out.rglob("*"))


def _text(v) -> str:
    return v if isinstance(v, str) else repr(v)


not_a_number = st.text(alphabet="abcxyz!,;: ", min_size=1, max_size=6).filter(
    lambda s: s.strip() and not s.strip().startswith("-"))
non_finite = st.sampled_from(["nan", "inf", "-inf"])


def numbers(*, max_value=None, min_value=None, **kw):
    return st.floats(min_value=min_value, max_value=max_value, allow_nan=False,
                     allow_infinity=False, **kw)


# --------------------------------------------------------------------------------- lab

@pytest.fixture(scope="module")
def lab_data(tmp_path_factory):
    root = tmp_path_factory.mktemp("labprops")
    info = make_dataset(root / "data", alphas=(0.4, 1.0), speeds=(0.1, 1.0), n_trials=1,
                        n_samples=100, seed=2)
    return root / "data", info["manifest"]


LAB_BAD = st.one_of(
    st.tuples(st.just("--p-value"), st.one_of(numbers(max_value=0.0), numbers(min_value=1.0),
                                              non_finite, not_a_number)),
    st.tuples(st.sampled_from(["--max-strain", "--grain-size", "--resolution",
                               "--density-coated", "--density-uncoated"]),
              st.one_of(numbers(max_value=0.0), non_finite, not_a_number)),
)


@FAST
@given(case=LAB_BAD)
def test_lab_refuses_meaningless_values(lab_data, case):
    folder, manifest = lab_data
    opt, value = case
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        _refused(["labdata", str(folder), "--manifest", str(manifest), "--out", str(out),
                  "--quiet", "--no-figures", f"{opt}={_text(value)}"], [opt], out)


# --------------------------------------------------------------------------------- reproduce

def _alpha_grids():
    one_point = numbers(min_value=0.0, max_value=1.0).map(lambda a: f"{a}:{a}:0.1")
    outside = st.lists(numbers(min_value=1.0001, max_value=100.0) | numbers(
        min_value=-100.0, max_value=-0.0001), min_size=1, max_size=3).map(
        lambda v: "0.5," + ",".join(map(repr, v)))
    bad_step = st.tuples(numbers(min_value=0, max_value=1), numbers(min_value=0, max_value=1),
                         numbers(max_value=0.0)).map(lambda t: ":".join(map(repr, t)))
    return st.one_of(one_point, outside, bad_step, not_a_number)


REPRODUCE_BAD = st.one_of(
    st.tuples(st.just("--alphas"), _alpha_grids()),
    st.tuples(st.just("--threshold"), st.integers(max_value=0) | st.integers(min_value=13)),
    st.tuples(st.just("--seed"), st.integers(max_value=-1)),
    st.tuples(st.sampled_from(["--configs", "--replacements"]), st.integers(max_value=0)),
    st.tuples(st.just("--workers"), st.integers(max_value=-1)),
    st.tuples(st.just("--n"), st.integers(max_value=63) | st.integers(min_value=10**13,
                                                                        max_value=10**18)),
    st.tuples(st.just("--rc"), numbers(max_value=0.999)),
)


@FAST
@given(case=REPRODUCE_BAD)
def test_reproduce_refuses_meaningless_values(case):
    opt, value = case
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        _refused(["reproduce", "--quiet", "--out", str(out), f"{opt}={_text(value)}"],
                 [opt], out)
        assert not out.exists()


# --------------------------------------------------------------------------------- paths

@FAST
@given(kind=st.sampled_from(["dir", "below_file", "empty", "proc"]),
       name=st.text(alphabet="abcdefgh_-", min_size=1, max_size=8))
def test_pack_refuses_unusable_output_paths(kind, name):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "out"
        root.mkdir()
        target = {"dir": root,
                  "below_file": root / "file" / f"{name}.gsd",
                  "empty": "",
                  "proc": f"/proc/{name}.gsd"}[kind]
        if kind == "below_file":
            (root / "file").write_text("x")
        before = sorted(root.rglob("*"))
        rc, err = _run(["pack", "--n", "5000", "--quiet", "--out", str(target)])
        assert rc == 1 and "Traceback" not in err
        assert "--out" in err and (kind == "empty" or str(target) in err)
        assert sorted(root.rglob("*")) == before


@FAST
@given(data=st.binary(min_size=0, max_size=200))
def test_garbage_gsd_and_grid_files_are_named(data):
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "junk.gsd").write_bytes(data)
        rc, err = _run(["rigidity", str(tmp / "junk.gsd"), "--out", str(tmp / "o" / "r.gsd")])
        assert rc == 1 and "junk.gsd" in err and "Traceback" not in err
        assert not (tmp / "o").exists()
        try:
            import json

            json.loads(data.decode())
            assume(False)  # valid JSON by chance: not this property
        except (UnicodeDecodeError, ValueError):
            pass
        (tmp / "grid.json").write_bytes(data)
        rc, err = _run(["sweep", "math:hypot", str(tmp / "grid.json"), str(tmp / "store")])
        assert rc == 1 and "grid.json" in err and "Traceback" not in err
        assert not (tmp / "store").exists()


# --------------------------------------------------------------------------------- lab reader

T = np.arange(12) * 0.5
D = np.arange(12) * 0.01
F = np.linspace(0.0, 0.3, 12)


@FAST
@given(row=st.integers(min_value=0, max_value=11),
       col=st.integers(min_value=0, max_value=2),
       bad=st.one_of(not_a_number.filter(lambda s: "," not in s and s.strip()),
                     st.sampled_from(["nan", "inf", ""])))
def test_lab_reader_names_file_and_line_of_a_bad_cell(row, col, bad):
    lines = [f"{t:.6g},{d:.6g},{f:.6g}" for t, d, f in zip(T, D, F, strict=True)]
    cells = lines[row].split(",")
    cells[col] = bad
    lines[row] = ",".join(cells)
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "rec.csv"
        p.write_text("time [s],displacement [mm],force [N]\n" + "\n".join(lines) + "\n")
        with pytest.raises(RecordingError) as info:
            read_recording(p)
    assert info.value.line == row + 2  # 1-based, after the header
    assert f"rec.csv, line {row + 2}:" in str(info.value)


@FAST
@given(text=st.text(alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"]),
                    max_size=300))
def test_lab_reader_reads_or_names_the_file(text):
    with tempfile.TemporaryDirectory() as tmp:
        p = Path(tmp) / "any.txt"
        p.write_text(text)
        try:
            rec = read_recording(p)
        except RecordingError as exc:
            assert "any.txt" in str(exc)
        else:  # a file that parses gives finite, ordered data
            assert np.all(np.isfinite(rec.force)) and np.all(np.diff(rec.time) >= 0)
            assert math.isfinite(float(rec.displacement[-1]))
