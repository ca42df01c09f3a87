import numpy as np
import pytest

from gelgrain import Box

from .reference import min_image


def test_matrix_and_volume():
    b = Box(2.0, 3.0, 4.0, 0.1, 0.2, 0.3)
    h = b.to_matrix()
    assert np.allclose(h, [[2, 0.3, 0.8], [0, 3, 1.2], [0, 0, 4]])
    assert b.volume == pytest.approx(24.0)
    assert np.allclose(Box.from_box(h).to_list(), b.to_list(), rtol=1e-14)
    assert Box.from_box(b.to_list()) == b
    assert Box.from_box({"Lx": 2, "Ly": 3, "Lz": 4, "xy": 0.1, "xz": 0.2, "yz": 0.3}) == b


@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.2, -0.1, 0.15)])
def test_wrap_and_images_roundtrip(rng, tilt):
    b = Box(5.0, 6.0, 7.0, *tilt)
    x = rng.normal(0, 20, (500, 3))
    w, img = b.wrap_positions(x)
    s = b.make_fractional(w)
    assert np.all(s >= -0.5 - 1e-12) and np.all(s < 0.5 + 1e-12)
    assert np.allclose(b.unwrap(w, img), x, atol=1e-9)


@pytest.mark.parametrize("tilt", [(0, 0, 0), (0.3, 0.1, -0.2)])
def test_min_image_matches_reference(rng, tilt):
    b = Box(5.0, 6.0, 7.0, *tilt)
    d = rng.uniform(-1.5, 1.5, (1000, 3))  # short vectors: min image well defined
    shifted = d + np.array([1, -2, 1]) @ b.to_matrix().T
    assert np.allclose(b.wrap(shifted), d, atol=1e-12)
    assert np.allclose(b.wrap(shifted), min_image(shifted, b.to_matrix()), atol=1e-12)


def test_bad_box():
    with pytest.raises(ValueError, match="Lx"):
        Box(-1.0, 1.0, 1.0)
    with pytest.raises(ValueError, match="finite"):
        Box(1.0, float("nan"), 1.0)
    with pytest.raises(ValueError, match="upper triangular"):
        Box.from_box(np.ones((3, 3)))
