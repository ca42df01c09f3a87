"""io.tables: the one CSV writer (plain tables, and tables with a header) and its reader."""

import csv
import json
import math

from gelgrain import __version__
from gelgrain.io.tables import read_csv, write_csv


def test_plain_table_columns_and_formats(tmp_path):
    rows = [{"a": 0.1 + 0.2, "b": True, "c": "x", "extra": 1}, {"a": math.nan, "b": False}]
    p = write_csv(tmp_path / "t.csv", rows, ("c", "a", "b"), float_format=".6g")
    text = p.read_text()
    assert not text.startswith("#") and "\r" not in text
    got = list(csv.DictReader(text.splitlines()))
    assert list(got[0]) == ["c", "a", "b"]  # the given order, extra keys left out
    assert got[0] == {"c": "x", "a": "0.3", "b": "True"}
    assert got[1] == {"c": "", "a": "nan", "b": "False"}  # a missing key: an empty cell
    write_csv(tmp_path / "u.csv", rows, ("a", "c"), float_format=".6g", nonfinite="")
    got = list(csv.DictReader((tmp_path / "u.csv").read_text().splitlines()))
    assert got == [{"a": "0.3", "c": "x"}, {"a": "", "c": ""}]


def test_header_lines_and_exact_floats(tmp_path):
    rows = [{"x": 0.1 + 0.2}, {"x": 1.0, "y": 2}]
    p = write_csv(tmp_path / "h.csv", rows, header={"seed": 3, "params": {"k": [1, 2]}})
    lines = p.read_text().splitlines()
    assert lines[0] == f"# gelgrain_version: {json.dumps(__version__)}"
    assert json.loads(lines[1].split(": ", 1)[1]) == 3
    assert json.loads(lines[2].split(": ", 1)[1]) == {"k": [1, 2]}
    got = list(csv.DictReader(lines[3:]))
    assert list(got[0]) == ["x", "y"]  # default columns: every key, in order of appearance
    assert float(got[0]["x"]) == 0.1 + 0.2  # repr: exact
    assert got[1] == {"x": "1.0", "y": "2"}
    assert not list(tmp_path.glob(".*"))  # no temporary file left


def test_read_csv_returns_what_write_csv_wrote(tmp_path):
    """The header's JSON values and the rows come back; a value holding ': ' or a comma
    survives (csv quoting, a header split on its first separator only)."""
    rows = [{"a": 1.5, "b": "x, y: z"}, {"a": 2.0, "b": ""}]
    hdr = {"command": "gelgrain test", "note": "a: b", "params": {"k": [1, 2]}}
    p = write_csv(tmp_path / "r.csv", rows, header=hdr)
    got_hdr, got = read_csv(p)
    assert got_hdr == {"gelgrain_version": __version__, **hdr}
    assert got == [{"a": "1.5", "b": "x, y: z"}, {"a": "2.0", "b": ""}]
    assert read_csv(write_csv(tmp_path / "plain.csv", rows)) == ({}, got)
