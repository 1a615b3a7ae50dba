"""The validator repeats the plan format's constants instead of importing them
(it shares no code with the planners); these tests pin its copies to the values
the planners write with, so the two can never drift apart unnoticed."""

from __future__ import annotations

import inspect

import pytest

from mrcr_ompl import plan_format, validate
from mrcr_ompl.grasp import REACH_WALL_CLEARANCE
from mrcr_ompl.motion.vg_rvo import VgRvoSettings
from mrcr_ompl.motion.vg_rvo.settings import ARRIVAL_TOLERANCE
from mrcr_ompl.timing import planar, synchronized


def test_the_validator_reads_the_format_tag_the_planners_write():
    assert validate.PLAN_FORMAT == plan_format.PLAN_FORMAT
    plan = plan_format.Plan(scene_name="s", scene_sha256="0" * 64, task_planner="greedy", motion_planner="vg",
                            lookahead=True, seed=0, makespan=0.0, planning_time=0.0, assignments={}, events=[],
                            trajectories={})
    assert plan.to_json()["format"] == validate.PLAN_FORMAT


def test_the_validator_allows_the_sample_interval_the_planners_sample_at():
    assert validate.MAX_SAMPLE_INTERVAL == plan_format.MAX_SAMPLE_INTERVAL
    for timing in (planar.time_parameterize, synchronized.time_synchronized):
        default = inspect.signature(timing).parameters["sample_interval"].default
        assert default == plan_format.MAX_SAMPLE_INTERVAL, timing.__name__
    assert VgRvoSettings().time_step <= plan_format.MAX_SAMPLE_INTERVAL


@pytest.mark.parametrize("name", ["SPEED_SLACK_FRACTION", "SPEED_SLACK_ABSOLUTE", "ACCEL_SLACK_FRACTION",
                                  "ACCEL_SLACK_ABSOLUTE"])
def test_synchronized_timing_checks_its_trajectories_with_the_validators_slack(name):
    assert getattr(synchronized, name) == getattr(validate, name)


def test_grasp_poses_keep_the_gap_ends_clear_by_more_than_the_validator_and_executors_need():
    # A robot picks from up to ARRIVAL_TOLERANCE away from its grasp pose, which
    # shifts its reach segment by as much; the segment must still pass the gap
    # ends by more than the validator's tolerance, and must not swing past an end
    # on the way (the argument needs twice the shift).
    assert REACH_WALL_CLEARANCE > 2 * ARRIVAL_TOLERANCE + validate.GEOMETRIC_TOLERANCE
