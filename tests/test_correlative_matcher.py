"""Olson's correlative scan matcher, Karto's way: its grid, its search, its answers."""

import math

import numpy as np
import pytest

from turtlescout.robot.mapping.correlative_matcher import (
    MAX_VARIANCE,
    OCCUPIED,
    MatcherParams,
    ResponseGrid,
    _coarse,
    _penalties,
    _window_sums,
    match_scan,
    score_poses,
)


def room_points(rng: np.random.Generator, n: int = 400) -> np.ndarray:
    """Points on the walls of a 4 x 3 m room and on a box inside, in no order."""
    t = rng.uniform(0.0, 1.0, n)
    side = rng.integers(0, 5, n)
    x = np.select([side == 0, side == 1, side == 2, side == 3],
                  [-2.0 + 4.0 * t, -2.0 + 4.0 * t, -2.0 * np.ones(n), 2.0 * np.ones(n)],
                  0.4 + 0.5 * t)
    y = np.select([side == 0, side == 1, side == 2, side == 3],
                  [-1.5 * np.ones(n), 1.5 * np.ones(n), -1.5 + 3.0 * t, -1.5 + 3.0 * t],
                  0.3 * np.ones(n))
    return np.column_stack([x, y])


def transformed(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """``points`` in the frame of ``pose`` (x, y, theta): the scan a robot there sees."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = points - pose[:2]
    return np.column_stack([c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1]])


@pytest.mark.parametrize("lead, shape, step", [((), (4, 3), 2), ((3,), (2, 5), 1),
                                               ((2, 2), (3, 3), 3)])
def test_window_sums_are_their_definition(lead, shape, step):
    rng = np.random.default_rng(5)
    table = rng.integers(0, 101, (40, 50)).astype(np.uint8)
    rows = rng.integers(0, 40 - step * (shape[0] - 1), (*lead, 30))
    cols = rng.integers(0, 50 - step * (shape[1] - 1), (*lead, 30))
    got = _window_sums(table, rows, cols, shape, step)
    assert got.shape == (*lead, *shape) and got.dtype == np.int32
    for index in np.ndindex(*lead, *shape):
        *k, a, b = index
        want = sum(int(table[r + step * a, c + step * b])
                   for r, c in zip(rows[tuple(k)], cols[tuple(k)], strict=True))
        assert got[index] == want
    with pytest.raises(IndexError):
        _window_sums(table, rows + 40, cols, shape, step)


def test_the_grid_is_karto_s_max_combined_square_kernel():
    rng = np.random.default_rng(1)
    pts = rng.uniform(0.0, 0.3, (12, 2))
    res, sigma = 0.01, 0.03
    grid = ResponseGrid.from_points(pts, res, sigma, margin=0.0)
    half = round(2 * sigma / res)
    cells = np.floor((pts - grid.origin) / res).astype(int)
    want = np.zeros_like(grid.levels, dtype=int)
    a = np.arange(-half, half + 1)
    kernel = np.rint(OCCUPIED * np.exp(-0.5 * ((a[:, None] ** 2 + a[None, :] ** 2) * res**2)
                                       / sigma**2)).astype(int)
    for j, i in cells:  # SmearPoint, one point at a time
        patch = want[i - half:i + half + 1, j - half:j + half + 1]
        np.maximum(patch, kernel, out=patch)
    assert np.array_equal(grid.levels, want)
    assert (grid.levels[cells[:, 1], cells[:, 0]] == OCCUPIED).all()
    assert grid.lookup(pts).min() == 1.0 and grid.lookup(np.array([[50.0, 50.0]]))[0] == 0


def test_the_coarse_search_finds_the_exhaustive_search_s_best():
    """Branch and bound skips blocks, never the best candidate or its band."""
    rng = np.random.default_rng(2)
    world = room_points(rng)
    params = MatcherParams(search_half_width=0.1, coarse_angle_half_width=0.1)
    grid = ResponseGrid.from_points(world, params.search_resolution, params.smear_deviation,
                                    margin=params.search_half_width)
    truth = np.array([0.3, -0.2, 0.4])
    scan = transformed(world[:150], truth) + rng.normal(0.0, 0.005, (150, 2))
    prior = truth + np.array([0.04, -0.03, 0.05])
    stage = _coarse(grid, scan, prior, params, params.coarse_angle_half_width)
    # Every candidate of the lattice, scored one pose at a time.
    cand = [(prior[0] + stage.offsets[j] * 0.01, prior[1] + stage.offsets[i] * 0.01,
             prior[2] + th) for th in stage.angles for i in range(len(stage.offsets))
            for j in range(len(stage.offsets))]
    raw = score_poses(grid, scan, np.array(cand)).reshape(stage.responses.shape)
    brute = raw * _penalties(prior[:2], stage.offsets, stage.angles, prior, params)
    assert stage.best == pytest.approx(brute.max(), abs=1e-6)
    band = brute >= brute.max() - 0.1
    np.testing.assert_allclose(stage.responses[band], brute[band], atol=1e-6)
    assert (stage.responses[~band] < brute.max() - 0.1 + 1e-6).all()


@pytest.mark.parametrize("offset", [(0.12, -0.08, 0.15), (-0.2, 0.05, -0.3), (0.0, 0.0, 0.0)])
def test_a_scan_is_matched_back_to_where_it_was_taken(offset):
    rng = np.random.default_rng(3)
    world = room_points(rng, 600)
    truth = np.array([0.5, 0.2, 0.7])
    scan = transformed(world[::2], truth)
    params = MatcherParams()
    grid = ResponseGrid.from_points(world, params.search_resolution, params.smear_deviation,
                                    margin=params.search_half_width)
    match = match_scan(grid, scan, truth + np.array(offset), params)
    assert np.hypot(*(match.pose[:2] - truth[:2])) < 0.015
    assert abs(match.pose[2] - truth[2]) < 0.01
    assert match.response > 0.9
    assert 0 < match.covariance[0, 0] < 0.01 and 0 < match.covariance[2, 2] < 0.01


def test_the_angle_window_widens_when_nothing_scores():
    """A heading 1 rad off, beyond the 0.349 rad window: the response expansion
    (20 degrees at a time) still finds it, and without it there is no match."""
    world = np.column_stack([np.linspace(2.0, 3.0, 100), np.zeros(100)])  # a far wall
    truth = np.array([0.0, 0.0, 1.0])
    scan = transformed(world, truth)
    params = MatcherParams(smear_deviation=0.02)
    grid = ResponseGrid.from_points(world, 0.01, 0.02, margin=0.25)
    found = match_scan(grid, scan, np.zeros(3), params)
    assert abs(found.pose[2] - 1.0) < 0.02 and found.response > 0.5
    fixed = MatcherParams(smear_deviation=0.02, use_response_expansion=False)
    lost = match_scan(grid, scan, np.zeros(3), fixed)
    assert lost.response == 0.0 and lost.covariance[0, 0] == MAX_VARIANCE


def test_no_points_or_a_wrong_grid_give_clear_answers():
    params = MatcherParams()
    grid = ResponseGrid.from_points(np.array([[1.0, 1.0]]), 0.01, 0.1, margin=0.25)
    prior = np.array([0.1, 0.2, 0.3])
    empty = match_scan(grid, np.full((4, 2), np.nan), prior, params)
    np.testing.assert_array_equal(empty.pose, prior)
    assert empty.response == 0.0 and empty.covariance[1, 1] == MAX_VARIANCE
    with pytest.raises(ValueError, match="resolution"):
        match_scan(ResponseGrid.from_points(np.zeros((1, 2)), 0.05, 0.1, margin=0.0),
                   np.zeros((1, 2)), prior, params)
    with pytest.raises(ValueError, match="positive"):
        ResponseGrid.from_points(np.zeros((1, 2)), 0.0, 0.1, margin=0.0)


def test_the_loop_matcher_searches_metres_coarsely():
    rng = np.random.default_rng(4)
    world = room_points(rng, 600)
    truth = np.array([0.2, 0.1, 0.2])
    scan = transformed(world[::3], truth)
    loop = MatcherParams.loop()
    grid = ResponseGrid.from_points(world, loop.search_resolution, loop.smear_deviation,
                                    margin=loop.search_half_width)
    match = match_scan(grid, scan, truth + np.array([1.3, -0.9, 0.1]), loop)
    assert np.hypot(*(match.pose[:2] - truth[:2])) < 0.11
    assert match.response > 0.35
