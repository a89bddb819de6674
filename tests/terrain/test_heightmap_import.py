import numpy as np
import pytest
from PIL import Image

from quadinspect.errors import QuadinspectError
from quadinspect.terrain.heightmap_import import load_heightmap, save_png16, site_from_heightmaps


def _terrain(ny=40, nx=60):
    y, x = np.mgrid[0:ny, 0:nx]
    return 0.5 * np.sin(x / 7.0) + 0.02 * y - 1.0  # rises toward +y: orientation is checkable


def test_npy_round_trip_keeps_values_and_orientation(tmp_path):
    h = _terrain()
    np.save(tmp_path / "t.npy", h)
    back = load_heightmap(tmp_path / "t.npy", 0.2)
    np.testing.assert_array_equal(back, h)
    site = site_from_heightmaps([tmp_path / "t.npy"], resolution=0.2)
    assert site.world.bounds == pytest.approx((0.0, 0.0, 59 * 0.2, 39 * 0.2))
    # Row i is y = i * res: the ground at y = 0 is the first row.
    assert site.world.ground_height(np.array([0.0]), np.array([0.0]))[0] == pytest.approx(h[0, 0], abs=1e-6)
    assert site.world.ground_height(np.array([0.0]), np.array([39 * 0.2]))[0] == pytest.approx(h[-1, 0], abs=1e-6)


def test_npy_rescaled_to_an_elevation_range(tmp_path):
    np.save(tmp_path / "t.npy", _terrain())
    back = load_heightmap(tmp_path / "t.npy", 0.1, (-2.0, 3.0))
    assert back.min() == pytest.approx(-2.0) and back.max() == pytest.approx(3.0)


def test_png16_round_trip_within_quantisation(tmp_path):
    h = _terrain()
    lo, hi = -1.93, 5.33
    save_png16(tmp_path / "t.png", h, (lo, hi))
    with Image.open(tmp_path / "t.png") as im:
        assert im.mode.startswith("I;16")
        top_row = np.array(im)[0]
    back = load_heightmap(tmp_path / "t.png", 0.1, (lo, hi))
    assert back.shape == h.shape
    np.testing.assert_allclose(back, h, atol=(hi - lo) / 65535 / 2 + 1e-9)
    # Image row 0 is the north edge (largest y): it holds the last height row.
    np.testing.assert_allclose(lo + top_row * (hi - lo) / 65535, h[-1], atol=1e-4)


def test_tiles_are_concatenated_along_x(tmp_path):
    a, b = _terrain(20, 30), _terrain(20, 10) + 1.0
    np.save(tmp_path / "a.npy", a)
    np.save(tmp_path / "b.npy", b)
    site = site_from_heightmaps([tmp_path / "a.npy", tmp_path / "b.npy"], resolution=0.5)
    np.testing.assert_allclose(site.heightfield.heights, np.concatenate([a, b], axis=1), atol=1e-6)
    np.save(tmp_path / "c.npy", _terrain(21, 10))
    with pytest.raises(QuadinspectError, match="same number of rows"):
        site_from_heightmaps([tmp_path / "a.npy", tmp_path / "c.npy"], resolution=0.5)


def _save(tmp_path, name, array):
    path = tmp_path / name
    np.save(path, array)
    return path


@pytest.mark.parametrize(
    ("array", "match"),
    [
        (np.zeros((10, 10), np.int32), "float metres"),
        (np.zeros(10), "2D"),
        (np.zeros((2, 3, 4)), "2D"),
        (np.zeros((1, 10)), "at least 2"),
        (np.array([[0.0, np.nan], [1.0, 2.0]]), "NaN"),
        (np.array([[0.0, np.inf], [1.0, 2.0]]), "NaN/Inf"),
    ],
)
def test_malformed_npy_is_rejected_naming_the_file(tmp_path, array, match):
    path = _save(tmp_path, "bad.npy", array)
    with pytest.raises(QuadinspectError, match=match) as e:
        load_heightmap(path, 0.1)
    assert str(path) in str(e.value)


def test_other_bad_inputs_are_rejected(tmp_path):
    good = _save(tmp_path, "good.npy", _terrain())
    with pytest.raises(QuadinspectError, match="resolution must be > 0"):
        load_heightmap(good, 0.0)
    with pytest.raises(QuadinspectError, match="max > min"):
        load_heightmap(good, 0.1, (2.0, 1.0))
    with pytest.raises(QuadinspectError, match="not found"):
        load_heightmap(tmp_path / "missing.npy", 0.1)
    (tmp_path / "x.tif").write_bytes(b"\0")
    with pytest.raises(QuadinspectError, match="unsupported height map format"):
        load_heightmap(tmp_path / "x.tif", 0.1)
    (tmp_path / "junk.npy").write_text("not an array")
    with pytest.raises(QuadinspectError, match="not a readable .npy"):
        load_heightmap(tmp_path / "junk.npy", 0.1)
    (tmp_path / "junk.png").write_text("not an image")
    with pytest.raises(QuadinspectError, match="not a readable PNG"):
        load_heightmap(tmp_path / "junk.png", 0.1, (0.0, 1.0))


def test_8bit_png_and_png_without_range_are_rejected(tmp_path):
    Image.fromarray(np.zeros((8, 8), np.uint8)).save(tmp_path / "g8.png")
    with pytest.raises(QuadinspectError, match="8-bit") as e:
        load_heightmap(tmp_path / "g8.png", 0.1, (0.0, 1.0))
    assert "g8.png" in str(e.value)
    Image.fromarray(np.zeros((8, 8, 3), np.uint8)).save(tmp_path / "rgb.png")
    with pytest.raises(QuadinspectError, match="8-bit"):
        load_heightmap(tmp_path / "rgb.png", 0.1, (0.0, 1.0))
    save_png16(tmp_path / "g16.png", _terrain(), (-2.0, 2.0))
    with pytest.raises(QuadinspectError, match="elevation-range"):
        load_heightmap(tmp_path / "g16.png", 0.1)
