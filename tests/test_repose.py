"""Angle of repose: the flank fit (against SciPy and an exact ridge), the angle's rise with sliding
friction and with rolling resistance, and the calibrated default (``gelgrain repose``)."""

import csv
import functools
import json
import math

import numpy as np
import pytest
from scipy import stats

from gelgrain import __version__
from gelgrain.analysis.heap import fit_line, fit_ridge
from gelgrain.cli import main
from gelgrain.io.granular_gsd import read_granular_state
from gelgrain.studies import repose as rp

# small heaps: a column 12 wide, 24 high, 4 deep (486 grains, a crest about 7 diameters high,
# 3 grains across), each run about 10 s on one core
SMALL = {"width": 12.0, "height": 24.0, "depth": 4.0, "box_x": 100.0}
# the settings of the ordering test (one seed each; the angle saturates in mu above about
# 0.3, so the mu steps are low): sliding friction at mu_roll = 0.2, rolling resistance at mu
# = 0.5; (0.5, 0.2) is in both
MU_STEPS, MU_STEPS_ROLL = (0.0, 0.1, 0.5), 0.2
ROLL_STEPS, ROLL_STEPS_MU = (0.0, 0.2, 0.6), 0.5
# the calibrated range holds for the study's heaps (900 grains); at 486 grains one seed's
# angle scatters by about 1 degree and sits up to about 1 degree off the larger heaps' (at
# the defaults 22.32, 21.41 against 21.25, 21.74; see repose.CALIBRATION): a 2-seed mean
# within 2.5 degrees of the range
TOLERANCE = 2.5


def test_fit_line_matches_scipy():
    rng = np.random.default_rng(0)
    x = np.linspace(-3.0, 7.0, 23)
    y = 1.5 - 0.4 * x + rng.normal(0.0, 0.2, x.size)
    a, b, se = fit_line(x, y)
    ref = stats.linregress(x, y)
    assert np.isclose(b, ref.slope, rtol=1e-12) and np.isclose(a, ref.intercept, rtol=1e-12)
    assert np.isclose(se, ref.stderr, rtol=1e-10)


@pytest.mark.parametrize("theta", [12.0, 22.0, 35.0])
def test_fit_ridge_recovers_the_angle_of_an_exact_ridge(theta):
    """Grains whose tops lie on a trapezoid with flanks at theta (one per bin, the others
    buried below): both flanks at theta, error zero."""
    t = math.tan(math.radians(theta))
    xc = np.arange(-30, 30) + 0.5
    h = np.clip(10.0 - t * (np.abs(xc) - 3.0), 0.5, 10.0)  # crest 10 over |x| < 3
    d = np.full(xc.size, 1.0)
    top = np.c_[xc, np.zeros_like(xc), h - 0.5]
    buried = np.c_[xc, np.zeros_like(xc), 0.5 * (h - 0.5)]
    fit = fit_ridge(np.r_[top, buried], np.r_[d, d], floor=0.0, x_range=(-30.0, 30.0))
    for f in (fit.left, fit.right):
        assert f.angle_deg == pytest.approx(theta, abs=1e-9)
        assert f.angle_err_deg == pytest.approx(0.0, abs=1e-6)
        assert np.all((f.h >= 2.0 - 1e-12) & (f.h <= 8.0 + 1e-12))  # 0.2 to 0.8 of the crest
    assert fit.left.slope > 0 > fit.right.slope
    assert fit.angle_deg == pytest.approx(theta, abs=1e-9) and fit.crest == 10.0


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """``gelgrain repose`` at the defaults on the small heap, seeds 1 and 2: its folder."""
    out = tmp_path_factory.mktemp("repose")
    args = ["repose", "--seeds", "2", "--out", str(out), "--quiet"]
    for k, v in SMALL.items():
        args += [f"--{k.replace('_', '-')}", str(v)]
    assert main(args) == 0
    return out


@functools.cache
def _angle(mu, mu_roll):
    return rp.collapse(mu, mu_roll, seed=1, **SMALL)["fit"].angle_deg


def _rows(out):
    text = (out / "repose.csv").read_text().splitlines()
    return list(csv.DictReader(ln for ln in text if not ln.startswith("#")))


def test_angle_rises_with_friction_and_rolling_resistance():
    """Three sliding frictions, three rolling resistances, one seed each (the same column):
    ordered. Measured 9.9 < 15.0 < 21.2 (mu) and 16.0 < 21.2 < 23.9 (mu_roll) degrees: steps
    of 2.7 degrees and more, against a scatter of about 1 degree between seeds."""
    by_mu = [_angle(mu, MU_STEPS_ROLL) for mu in MU_STEPS]
    by_roll = [_angle(ROLL_STEPS_MU, mr) for mr in ROLL_STEPS]
    assert by_mu[0] < by_mu[1] < by_mu[2], by_mu
    assert by_roll[0] < by_roll[1] < by_roll[2], by_roll


def test_repose_command_at_the_defaults(default_run):
    """The uncoated heap at the default mu, mu_roll stands in the calibrated range (20-25
    degrees at the study's 900 grains), widened by TOLERANCE for the small heap."""
    out = default_run
    rows = _rows(out)
    tag = rp.tag(rp.DEFAULT_MU, rp.DEFAULT_MU_ROLL)
    assert (out / f"side_view_{tag}.png").stat().st_size > 10000
    text = (out / "repose.csv").read_text().splitlines()
    head = {ln[2:].split(": ", 1)[0]: json.loads(ln[2:].split(": ", 1)[1])
            for ln in text if ln.startswith("# ")}
    assert head["gelgrain_version"] == __version__ and head["seeds"] == [1, 2]
    assert head["parameters"]["width"] == SMALL["width"]
    assert [int(r["seed"]) for r in rows] == [1, 2]
    angles = [float(r["angle_deg"]) for r in rows]
    assert float(rows[0]["mean_deg"]) == pytest.approx(np.mean(angles))
    assert float(rows[0]["std_deg"]) == pytest.approx(np.std(angles, ddof=1))
    lo, hi = rp.CALIBRATED_RANGE
    assert lo - TOLERANCE < np.mean(angles) < hi + TOLERANCE, angles
    st, meta = read_granular_state(out / f"heap_{tag}_seed1.gsd", with_metadata=True)
    assert meta["seed"] == 1 and meta["mu"] == rp.DEFAULT_MU and st.n == meta["n"]
    assert meta["gelgrain_version"] == __version__


def test_repose_command_refuses_bad_options(tmp_path):
    assert main(["repose", "--mu", "-0.1", "--out", str(tmp_path / "a")]) == 1
    assert main(["repose", "--lo", "0.9", "--hi", "0.5", "--out", str(tmp_path / "b")]) == 1
    assert main(["repose", "--box-x", "20", "--out", str(tmp_path / "c")]) == 1
    assert not any(tmp_path.iterdir())
