"""Kept solutions (``mrcr-solution/1``): a real planner's timed path, written,
read back and checked again by the exact composite checker; and their figures."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
from click.testing import CliRunner

from mrcr_ompl.cli import main
from mrcr_ompl.coupled import query_figure
from mrcr_ompl.coupled.planners import solve
from mrcr_ompl.coupled.query_make import query_from_scene
from mrcr_ompl.coupled.solution import QuerySolution, SolutionError, solution_file
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import SynchronizedTrajectory
from tests.helpers import ROOT

SCENE = ROOT / "scenes" / "exp2" / "scattered-wide-k3-n10-s0.json"
#: A point outside the room's west wall (m).
OUTSIDE = [-0.5, 2.0]


@pytest.fixture(scope="module")
def solution() -> QuerySolution:
    """ompl-rrtconnect's answer to: r1 and r2 drive from the depot into the empty
    room (r3 stays parked)."""
    query = query_from_scene(Scene.load(SCENE), goals={"r1": (1.0, 3.8), "r2": (4.0, 3.8)}, present=[],
                             name="both-in", time_limit=5.0, seed=3)
    result = solve(query, "ompl-rrtconnect")
    assert result.solved and result.trajectory is not None, result.message
    return QuerySolution(query, "ompl-rrtconnect", "ompl-rrtconnect", 0, 3, result.stats.planning_time,
                         result.stats.path_length, result.stats.makespan, result.trajectory)


def test_a_real_solution_round_trips_through_its_file_and_passes_its_check(solution, tmp_path):
    path = solution_file(tmp_path, "both-in", "ompl-rrtconnect", 0)
    assert path == tmp_path / "both-in" / "ompl-rrtconnect-run0.json"
    path.parent.mkdir()
    solution.save(path)
    again = QuerySolution.load(path)
    assert again.to_dict() == solution.to_dict()
    assert np.array_equal(again.trajectory.xy, solution.trajectory.xy), "kept at full precision"
    assert again.check() == []
    assert again.check(solution.query) == []


def _with_samples(solution: QuerySolution, xy: np.ndarray) -> QuerySolution:
    return replace(solution, trajectory=SynchronizedTrajectory(solution.trajectory.t, xy))


def test_a_path_moved_through_a_wall_fails_the_check_naming_the_robot(solution):
    xy = np.array(solution.trajectory.xy, float)
    middle = len(xy) // 2
    xy[middle - 1:middle + 2, 0] = OUTSIDE   # r1 out of the room, for three samples
    problems = _with_samples(solution, xy).check()
    assert any(p.startswith("r1 leaves the free space or hits an object or a parked robot between t=")
               for p in problems), problems
    assert any(p.startswith("r1 moves at ") for p in problems), "the jump is also far too fast"


def test_a_path_that_stops_short_of_its_goal_or_another_query_fails_the_check(solution):
    xy = np.array(solution.trajectory.xy, float)
    short = _with_samples(solution, xy[:-1].copy())
    short = replace(short, trajectory=SynchronizedTrajectory(solution.trajectory.t[:-1], xy[:-1]))
    assert any("from its goal at the trajectory's last sample" in p for p in short.check())
    other = query_from_scene(solution.query.scene, goals={"r1": (1.0, 4.2)}, present=[], name="other")
    assert solution.check(other)[0].startswith("the solution was made for another query than 'other'")


def test_a_solution_file_with_a_robot_missing_is_refused_naming_the_field(solution, tmp_path):
    document = solution.to_dict()
    del document["trajectory"]["robots"]["r2"]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(document))
    with pytest.raises(SolutionError, match=r"trajectory\.robots: must be the query's robots in its order \(r1, r2\)"):
        QuerySolution.load(path)


def test_query_validate_checks_a_kept_solution_exit_0_or_2(solution, tmp_path):
    good, bad = tmp_path / "good.json", tmp_path / "bad.json"
    solution.save(good)
    xy = np.array(solution.trajectory.xy, float)
    xy[len(xy) // 2, 1] = OUTSIDE   # r2 out of the room
    _with_samples(solution, xy).save(bad)
    result = CliRunner().invoke(main, ["query", "validate", str(good)])
    assert result.exit_code == 0, result.output
    assert "valid solution of query 'both-in' by ompl-rrtconnect run 0 (seed 3)" in result.output
    result = CliRunner().invoke(main, ["query", "validate", str(bad)])
    assert result.exit_code == 2
    assert "invalid solution of query 'both-in'" in result.output and "r2 " in result.output


# -- figures -----------------------------------------------------------------------------


def _circles(ax) -> list[tuple[float, float, float]]:
    from matplotlib.patches import Circle

    return [(*patch.center, patch.radius) for patch in ax.patches if isinstance(patch, Circle)]


def test_a_query_figure_draws_each_start_and_goal_and_the_parked_robots(solution):
    from matplotlib.figure import Figure

    query = query_from_scene(solution.query.scene, goals={"r1": (1.0, 3.8)}, present=[], name="r1-in")
    ax = Figure().add_subplot()
    query_figure.draw_query(ax, query)
    circles = _circles(ax)
    radius = query.scene.robots[0].radius
    for centre in (query.starts[0], query.goals[0], *query.static_discs[:, :2]):
        assert any(np.allclose((x, y), centre) and r == radius for x, y, r in circles), centre
    assert len(circles) == 4, "r1's start and goal, r2 and r3 parked"


def test_a_solution_figure_draws_each_robots_timed_path(solution):
    from matplotlib.figure import Figure

    ax = Figure().add_subplot()
    query_figure.draw_solution(ax, solution)
    samples = len(solution.trajectory.t)
    drawn = [np.column_stack(line.get_data()) for line in ax.lines if len(line.get_xdata()) == samples]
    assert len(drawn) == 2
    for position in range(2):
        assert any(np.allclose(line, solution.trajectory.xy[:, position]) for line in drawn)


def test_mrcr_plot_writes_figures_of_a_query_and_a_solution(solution, tmp_path):
    solution_path, query_path = tmp_path / "solution.json", tmp_path / "query.json"
    solution.save(solution_path)
    solution.query.save(query_path)
    for source in (query_path, solution_path):
        figure = tmp_path / f"{source.stem}.png"
        result = CliRunner().invoke(main, ["plot", str(source), "-o", str(figure)])
        assert result.exit_code == 0, result.output
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    result = CliRunner().invoke(main, ["plot", str(query_path), "--kind", "spacetime", "-o", str(tmp_path / "x.png")])
    assert result.exit_code == 2 and "a query has only --kind snapshot" in result.output
