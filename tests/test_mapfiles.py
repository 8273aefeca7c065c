"""ROS map_server map files: PGM + YAML."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from turtlescout.msgs import OccupancyGrid
from turtlescout.outputs.mapfiles import read_ros_map, write_ros_map


def pgm_pixels(path: Path) -> tuple[bytes, np.ndarray]:
    """Header line (magic) and pixel rows of a P5 file written without comments after dims."""
    raw = path.read_bytes()
    lines = raw.split(b"\n", 4)
    magic, dims, maxval = lines[0], lines[2], lines[3]
    assert lines[1].startswith(b"#")
    w, h = (int(v) for v in dims.split())
    assert maxval == b"255"
    body = lines[4]
    assert len(body) == w * h
    return magic, np.frombuffer(body, dtype=np.uint8).reshape(h, w)


def random_grid(seed: int = 0, shape: tuple[int, int] = (37, 53)) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    data = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=shape)
    return OccupancyGrid(1.5, 0.05, -1.2345678901, 2.0000000001, data, frame_id="odom")


def test_round_trip(tmp_path: Path) -> None:
    grid = random_grid()
    pgm, yml = write_ros_map(grid, tmp_path / "sub" / "run.v1")
    assert pgm == tmp_path / "sub" / "run.v1.pgm" and pgm.exists()
    assert yml == tmp_path / "sub" / "run.v1.yaml" and yml.exists()
    back = read_ros_map(yml)
    assert back.data.dtype == np.int8
    np.testing.assert_array_equal(back.data, grid.data)
    assert back.resolution == grid.resolution
    assert (back.origin_x, back.origin_y) == (grid.origin_x, grid.origin_y)
    assert back.frame_id == "map"


def test_pgm_header_and_values(tmp_path: Path) -> None:
    grid = random_grid(1)
    pgm, _ = write_ros_map(grid, tmp_path / "m")
    magic, pix = pgm_pixels(pgm)
    assert magic == b"P5"
    assert pix.shape == grid.data.shape
    flipped = np.flipud(grid.data)
    assert (pix[flipped == -1] == 205).all()
    assert (pix[flipped == 0] == 254).all()
    assert (pix[flipped == 100] == 0).all()


def test_yaml_fields(tmp_path: Path) -> None:
    grid = random_grid(2)
    _, yml = write_ros_map(grid, tmp_path / "m")
    meta = yaml.safe_load(yml.read_text())
    assert meta == {
        "image": "m.pgm",
        "resolution": 0.05,
        "origin": [grid.origin_x, grid.origin_y, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
        "mode": "trinary",
    }


def test_top_row_is_max_y(tmp_path: Path) -> None:
    data = np.full((4, 3), OccupancyGrid.FREE, dtype=np.int8)
    data[3, 0] = OccupancyGrid.OCCUPIED  # highest y, lowest x: the image's top-left
    data[0, 2] = OccupancyGrid.UNKNOWN  # lowest y, highest x: the image's bottom-right
    pgm, _ = write_ros_map(OccupancyGrid(0.0, 0.1, 0.0, 0.0, data), tmp_path / "m")
    _, pix = pgm_pixels(pgm)
    assert pix.tolist() == [[0, 254, 254], [254, 254, 254], [254, 254, 254], [254, 254, 205]]


def test_read_negate_and_comments(tmp_path: Path) -> None:
    # A hand-written map with a comment in the header and negate: 1.
    (tmp_path / "h.pgm").write_bytes(b"P5\n# hi\n2 1\n# more\n255\n" + bytes([255, 0]))
    (tmp_path / "h.yaml").write_text(
        "image: h.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 0.0]\nnegate: 1\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    grid = read_ros_map(tmp_path / "h.yaml")
    assert grid.data.tolist() == [[100, 0]]
    assert (grid.origin_x, grid.origin_y, grid.resolution) == (1.0, 2.0, 0.1)


def test_read_rejects_rotated_origin(tmp_path: Path) -> None:
    write_ros_map(random_grid(), tmp_path / "m")
    yml = tmp_path / "m.yaml"
    yml.write_text(yml.read_text().replace(", 0.0]", ", 0.5]"))
    with pytest.raises(ValueError, match="yaw"):
        read_ros_map(yml)
