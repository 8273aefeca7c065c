"""The SE(2) pose graph (turtlescout/robot/mapping/pose_graph.py): loop closure removes
drift, a robust kernel shrugs off a wrong loop, angles wrap, bad edges are refused."""

import math

import numpy as np
import pytest

from turtlescout.geometry import Pose2D, wrap_angle
from turtlescout.robot.mapping.pose_graph import COVARIANCE_FLOOR, PoseGraph

ODOMETRY_COV = np.diag([0.02**2, 0.02**2, 0.01**2])
LOOP_COV = np.diag([0.01**2, 0.01**2, 0.005**2])
DRIFT = 0.01  # rad of heading the odometry gains at every step (systematic)


def relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose b in the frame of pose a."""
    r = Pose2D(*a).relative(Pose2D(*b))
    return np.array([r.x, r.y, r.yaw])


def compose(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    c = Pose2D(*a).compose(Pose2D(*z))
    return np.array([c.x, c.y, c.yaw])


def square(steps_per_side: int = 10, side: float = 2.5) -> np.ndarray:
    """The true poses around a square, back to the start: steps_per_side * 4 + 1 nodes,
    turning 90 degrees at the last step of each side."""
    poses = [np.zeros(3)]
    for _ in range(4):
        for k in range(steps_per_side):
            p = compose(poses[-1], np.array([side / steps_per_side, 0.0, 0.0]))
            if k == steps_per_side - 1:
                p[2] = wrap_angle(p[2] + math.pi / 2)
            poses.append(p)
    return np.array(poses)


def chain_graph(truth: np.ndarray, drift: float = DRIFT, robust_loops: bool = True,
                start_yaw_guess: float | None = None) -> PoseGraph:
    """Odometry edges between consecutive true poses with `drift` rad added to each
    dtheta; every node's guess composed from the previous one (dead reckoning)."""
    graph = PoseGraph(robust_loops=robust_loops)
    graph.add_node(truth[0])
    guess = truth[0]
    for k in range(1, len(truth)):
        z = relative(truth[k - 1], truth[k]) + np.array([0.0, 0.0, drift])
        guess = compose(guess, z)
        graph.add_node(guess)
        graph.add_edge(k - 1, k, z, ODOMETRY_COV, "odometry")
    return graph


def position_errors(poses: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.linalg.norm(poses[:, :2] - truth[:, :2], axis=1)


def heading_errors(poses: np.ndarray, truth: np.ndarray) -> np.ndarray:
    return np.abs(wrap_angle(poses[:, 2] - truth[:, 2]))


def test_the_square_drifts_open_without_a_loop_edge():
    truth = square()
    graph = chain_graph(truth)
    poses = graph.optimize()
    assert np.linalg.norm(poses[-1, :2] - poses[0, :2]) > 0.5
    assert graph.loop_edges() == ()


@pytest.mark.parametrize("robust_loops", [True, False])
def test_one_loop_edge_closes_the_square_and_removes_the_drift(robust_loops):
    truth = square()
    graph = chain_graph(truth, robust_loops=robust_loops)
    last = len(truth) - 1
    loop = graph.add_edge(last, 0, relative(truth[last], truth[0]), LOOP_COV, "loop")
    poses = graph.optimize()
    assert np.linalg.norm(poses[last, :2] - poses[0, :2]) < 0.05
    assert position_errors(poses, truth).max() < 0.03
    assert heading_errors(poses, truth).max() < 0.01
    assert graph.loop_edges() == (loop,)
    np.testing.assert_array_equal(graph.poses, poses)


def square_with_a_wrong_loop(robust_loops: bool) -> tuple[np.ndarray, np.ndarray]:
    truth = square()
    graph = chain_graph(truth, robust_loops=robust_loops)
    for i, j in ((40, 0), (39, 1)):
        graph.add_edge(i, j, relative(truth[i], truth[j]), LOOP_COV, "loop")
    wrong = relative(truth[30], truth[5]) + np.array([2.0, 0.0, 0.0])  # 2 m off
    graph.add_edge(30, 5, wrong, LOOP_COV, "loop")
    return graph.optimize(), truth


def test_a_robust_kernel_shrugs_off_a_wrong_loop_closure():
    poses, truth = square_with_a_wrong_loop(robust_loops=True)
    assert position_errors(poses, truth).max() < 0.1
    assert heading_errors(poses, truth).max() < 0.05


def test_without_the_robust_kernel_the_wrong_loop_bends_the_map():
    poses, truth = square_with_a_wrong_loop(robust_loops=False)
    assert position_errors(poses, truth).max() > 0.3


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_headings_and_measurements_across_plus_minus_pi(sign):
    # Out 2 m heading about -x (yaw just under pi), an about-turn in place, and back:
    # the headings cross the +-pi cut, the about-turn's dtheta is near +-pi, and the
    # loop edge from the last node to node 0 measures dtheta = +-pi.
    out = [np.array([-0.5 * k, 0.01 * k, math.pi - 0.02]) for k in range(5)]
    back = [np.array([p[0], p[1], wrap_angle(p[2] + math.pi)]) for p in reversed(out)]
    truth = np.array(out + back)
    graph = chain_graph(truth)
    last = len(truth) - 1
    z = relative(truth[last], truth[0])
    assert abs(abs(z[2]) - math.pi) < 1e-9
    z[2] = sign * math.pi  # either spelling of the same about-turn
    graph.add_edge(last, 0, z, LOOP_COV, "loop")
    assert graph.loop_edges()[0].measurement[2] == pytest.approx(math.pi)
    poses = graph.optimize()
    assert np.all((poses[:, 2] > -math.pi) & (poses[:, 2] <= math.pi))
    assert position_errors(poses, truth).max() < 0.03
    assert heading_errors(poses, truth).max() < 0.01


def test_guesses_and_measurements_are_wrapped():
    graph = PoseGraph()
    graph.add_node([0.0, 0.0, 3 * math.pi])
    graph.add_node([1.0, 0.0, -math.pi])
    edge = graph.add_edge(0, 1, [-1.0, 0.0, 4 * math.pi], LOOP_COV, "odometry")
    assert edge.measurement[2] == pytest.approx(0.0, abs=1e-12)
    assert graph.poses[0, 2] == pytest.approx(math.pi)
    assert graph.poses[1, 2] == pytest.approx(math.pi)
    poses = graph.optimize()
    np.testing.assert_allclose(poses[1], [1.0, 0.0, math.pi], atol=1e-6)


def two_nodes() -> PoseGraph:
    graph = PoseGraph()
    graph.add_node([0.0, 0.0, 0.0])
    graph.add_node([1.0, 0.0, 0.0])
    return graph


@pytest.mark.parametrize("measurement, covariance, kind, why", [
    ([1.0, math.nan, 0.0], LOOP_COV, "link", "measurement is not finite"),
    ([1.0, 0.0, math.inf], LOOP_COV, "link", "measurement is not finite"),
    ([1.0, 0.0], LOOP_COV, "link", "measurement must be"),
    ([1.0, 0.0, 0.0], np.diag([0.01, math.inf, 0.01]), "link", "covariance is not finite"),
    ([1.0, 0.0, 0.0], np.diag([0.01, -0.01, 0.01]), "loop", "not positive definite"),
    ([1.0, 0.0, 0.0], [[0.01, 0.02, 0.0], [0.02, 0.01, 0.0], [0.0, 0.0, 0.01]], "loop",
     "not positive definite"),
    ([1.0, 0.0, 0.0], [[0.01, 0.005, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]], "link",
     "not symmetric"),
    ([1.0, 0.0, 0.0], np.eye(2), "link", "covariance must be 3x3"),
    ([1.0, 0.0, 0.0], LOOP_COV, "closure", "kind must be one of"),
])
def test_a_bad_edge_raises_one_line_naming_it(measurement, covariance, kind, why):
    graph = two_nodes()
    with pytest.raises(ValueError, match=r"^edge \(0, 1\): ") as caught:
        graph.add_edge(0, 1, measurement, covariance, kind)
    assert why in str(caught.value)
    assert "\n" not in str(caught.value)
    assert graph.edges == ()


@pytest.mark.parametrize("i, j, why", [(0, 2, "no node 2"), (-1, 1, "no node -1"),
                                       (1, 1, "two different nodes")])
def test_an_edge_to_a_missing_node_or_itself_is_refused(i, j, why):
    with pytest.raises(ValueError, match=rf"^edge \({i}, {j}\): .*{why}"):
        two_nodes().add_edge(i, j, [1.0, 0.0, 0.0], LOOP_COV, "link")


def test_a_bad_guess_is_refused_naming_the_node():
    graph = two_nodes()
    with pytest.raises(ValueError, match=r"^node 2: guess is not finite"):
        graph.add_node([0.0, math.nan, 0.0])
    assert len(graph) == 2


def test_a_singular_covariance_is_floored_and_still_solves():
    graph = two_nodes()
    edge = graph.add_edge(0, 1, [1.0, 0.5, 0.1], np.diag([0.01, 0.01, 0.0]), "link")
    assert np.linalg.eigvalsh(edge.covariance).min() == pytest.approx(COVARIANCE_FLOOR)
    np.testing.assert_allclose(graph.optimize()[1], [1.0, 0.5, 0.1], atol=1e-6)


def test_a_single_node_optimises_to_its_guess():
    graph = PoseGraph()
    assert graph.optimize().shape == (0, 3)
    assert graph.add_node([1.5, -2.0, 0.3]) == 0
    np.testing.assert_allclose(graph.optimize(), [[1.5, -2.0, 0.3]], atol=1e-9)
    assert len(graph) == 1


def test_a_chain_without_loops_optimises_to_its_guesses():
    truth = square()
    graph = chain_graph(truth, drift=0.0)
    guesses = graph.poses
    poses = graph.optimize()
    np.testing.assert_allclose(poses[:, :2], guesses[:, :2], atol=1e-6)
    np.testing.assert_allclose(wrap_angle(poses[:, 2] - guesses[:, 2]), 0.0, atol=1e-6)
    assert [e.kind for e in graph.edges] == ["odometry"] * (len(truth) - 1)


def test_nodes_added_after_an_optimise_keep_their_guesses_until_the_next():
    truth = square()
    graph = chain_graph(truth[:41])
    graph.add_edge(40, 0, relative(truth[40], truth[0]), LOOP_COV, "loop")
    optimised = graph.optimize()
    z = np.array([0.25, 0.0, 0.0])
    guess = compose(optimised[-1], z)
    assert graph.add_node(guess) == 41
    graph.add_edge(40, 41, z, ODOMETRY_COV, "link")
    np.testing.assert_array_equal(graph.poses[:41], optimised)
    np.testing.assert_allclose(graph.poses[41], guess)
    np.testing.assert_allclose(graph.optimize()[41], guess, atol=1e-4)


def test_a_node_with_no_edge_to_node_0_cannot_be_optimised():
    graph = two_nodes()
    graph.add_node([2.0, 0.0, 0.0])
    graph.add_edge(1, 2, [1.0, 0.0, 0.0], LOOP_COV, "link")
    with pytest.raises(ValueError, match=r"node\(s\) 1, 2 have no chain of edges to node 0"):
        graph.optimize()


def test_an_edge_is_frozen():
    edge = two_nodes().add_edge(0, 1, [1.0, 0.0, 0.0], LOOP_COV, "link")
    with pytest.raises(ValueError):
        edge.measurement[0] = 2.0
    with pytest.raises(AttributeError):
        edge.kind = "loop"  # type: ignore[misc]
