"""The cost oracle: can robot r retrieve object o from this world, when does the
retrieval end, and what is its timed trajectory.

A *retrieval* (a trip) starts at the robot's parking spot in the depot: drive to a
grasp pose beside the object, pick (``pick_time``), drive back, drop at the
parking spot (``drop_time``). Model ``vg`` plans the drive on the masked visibility
graph (:mod:`mrcr_ompl.motion.roadmap`) with the objects still in the world and the
other robots' parking spots as obstacles, ignores moving robots, and times it with
:mod:`mrcr_ompl.timing.planar`. The drive back retraces the drive out, so a trip
lasts ``2 * drive + pick + drop``.

Lookahead: objects that other robots are about to lift count as
gone from their lift time. The robot may then use a path through them, departing
late enough to reach each such object's footprint only after its lift.

Caching. Answers are exact and cached at three levels: the exact query; a
*witness* per (robot, object) -- a path found optimal with obstacle set W stays
optimal for every world Q with W subset of Q that does not contain any obstacle
the path touches, since adding obstacles never shortens a path -- and the timing of
each distinct path. The witness level is what makes the exact single-robot subset
DP cheap: over 2^n worlds only a few dozen Dijkstra runs per object are needed.
"""

from __future__ import annotations

import copy
import logging
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from mrcr_ompl.errors import BadInput
from mrcr_ompl.geometry import LOOKAHEAD_CLEARANCE, ObjectArrays
from mrcr_ompl.grasp import GripperModel, reach_suffices
from mrcr_ompl.motion.roadmap import Roadmap, RoadmapPath, RoadmapSettings
from mrcr_ompl.oracle.cache import OracleCache
from mrcr_ompl.oracle.exit_reservation import (
    CONGESTION_GROWTH,
    CONGESTION_PER_ROBOT,
    EXIT_RULES,
    HEAD_ON_DEPTH,
    ZONE_DEPTH,
    ExitReservation,
    Window,
    congestion_stretch,
    stretch_of,
)
from mrcr_ompl.oracle.meetings import MEETING_PENALTY, Meetings, TripUnderWay, earliest_clear
from mrcr_ompl.oracle.prediction import PREDICTION, PredictionTerms
from mrcr_ompl.oracle.retrieval import Retrieval, trip_samples
from mrcr_ompl.oracle.witnesses import WitnessList, holds
from mrcr_ompl.oracle.world import RobotCommitment, WorldState
from mrcr_ompl.scene import Scene
from mrcr_ompl.timing import MotionLimits, TimedPath, time_parameterize

logger = logging.getLogger(__name__)

#: Bumped whenever an answer of the oracle could change for the same inputs.
ORACLE_VERSION = 5

#: The oracle's cost models: ``vg`` ignores the other robots; ``vg-exit`` also
#: books the exit and stretches drives by congestion
#: (:mod:`mrcr_ompl.oracle.exit_reservation`).
ORACLE_MODELS = ("vg", "vg-exit")


@dataclass
class OracleStats:
    """Counters of the oracle's work (for plan ``stats`` and benchmarks)."""

    queries: int = 0
    exact_hits: int = 0
    witness_hits: int = 0
    dijkstra_runs: int = 0
    timings: int = 0
    #: Witnesses and drives read from the on-disk cache instead of computed.
    disk_hits: int = 0

    @property
    def cache_hits(self) -> int:
        return self.exact_hits + self.witness_hits


class CostOracle:
    """Retrieval feasibility, time and trajectory for MRCR task planners.

    Parameters
    ----------
    scene
        The instance.
    model
        The cost model: ``"vg"`` (visibility graph, other robots ignored) or
        ``"vg-exit"`` (the same trips, delayed until the exit is free).
    settings
        Roadmap margins; part of every cache key.
    congestion_per_robot
        Model ``vg-exit``'s relative slow-down of a drive per other robot on a
        trip at the same time (:func:`~mrcr_ompl.oracle.exit_reservation.congestion_stretch`).
    cache
        Path of an SQLite file that keeps the paths and drives across runs and
        processes (:mod:`mrcr_ompl.oracle.cache`); None: in memory only. Rows
        are written in batches: call :meth:`flush` (or :meth:`close`, or use the
        oracle as a context manager) before a worker process returns.
    motion
        The former name of ``model``: still accepted, with a DeprecationWarning,
        for one release.
    congestion_growth
        Model ``vg-exit``'s growth of the slow-down with the number of robots
        (:func:`~mrcr_ompl.oracle.exit_reservation.stretch_of`).
    exit_zone_depth
        Model ``vg-exit``'s depth (m) beyond a robot's radius of the zone around
        the exit gap that a passage books; None: the exit rule's own
        (:data:`~mrcr_ompl.oracle.exit_reservation.ZONE_DEPTH` for
        ``"reservation"``, :data:`~mrcr_ompl.oracle.exit_reservation.HEAD_ON_DEPTH`
        for ``"head-on"``).
    room_meetings
        Whether model ``vg-exit`` accounts for meetings with the other robots'
        trips in the room (:mod:`mrcr_ompl.oracle.meetings`): by holding the
        departure until it meets none, or with a ``meeting_penalty``, by
        the seconds each meeting costs.
    exit_rule
        How model ``vg-exit`` keeps a departure clear of the other robots' exit
        passages (:data:`~mrcr_ompl.oracle.exit_reservation.EXIT_RULES`):
        ``"reservation"`` books every passage within the exit's capacity;
        ``"head-on"`` books the vg-rvo executor's exit rule, a passage in
        clear of the passages home.
    meeting_penalty
        Seconds a room meeting adds to a trip's end in model ``vg-exit``, in
        place of holding its departure until it meets no trip under way (None:
        hold it). The executor does not wait for room meetings: it leaves as
        early as its own rules allow, and ORCA and the stall rule resolve the
        meeting at a cost.
    congestion_free, congestion_scale
        Model ``vg-exit``'s other robots on a trip that slow a drive down not at
        all, and the factor on the slow-down of the rest
        (:func:`~mrcr_ompl.oracle.exit_reservation.stretch_of`): 0 and 1 for the
        search; :meth:`predicting` sets the prediction's
        (:mod:`mrcr_ompl.oracle.prediction`).
    waiting_rules
        Whether model ``vg-exit`` books departures as the executor's waiting
        rule at the depot will hold them: no departure while another robot
        comes home near the first metres of the path or has just left beside
        its parking spot (:mod:`mrcr_ompl.oracle.meetings`).

    Examples
    --------
    >>> oracle = CostOracle(Scene.bundled("blocked-pair"), model="vg")
    >>> world = oracle.initial_world()
    >>> oracle.accessible("r1", "o1", world)
    True
    >>> sorted(oracle.apply(world, "r1", "o1").present)    # the next world
    ['o2']
    """

    def __init__(self, scene: Scene, model: str = "vg", settings: RoadmapSettings = RoadmapSettings(),
                 congestion_per_robot: float = CONGESTION_PER_ROBOT,
                 cache: str | os.PathLike[str] | None = None, *, motion: str | None = None,
                 congestion_growth: float = CONGESTION_GROWTH, exit_zone_depth: float | None = None,
                 room_meetings: bool = True, waiting_rules: bool = True, exit_rule: str = "head-on",
                 meeting_penalty: float | None = MEETING_PENALTY, congestion_free: float = 0.0,
                 congestion_scale: float = 1.0) -> None:
        if motion is not None:
            warnings.warn("CostOracle(motion=...) is now CostOracle(model=...): it names a cost model, not a "
                          "motion planner", DeprecationWarning, stacklevel=2)
            model = motion
        if model not in ORACLE_MODELS:
            raise ValueError(f"model: unknown cost model {model!r} (available: {', '.join(ORACLE_MODELS)})")
        if not (np.isfinite(congestion_per_robot) and congestion_per_robot >= 0.0):
            raise ValueError(f"congestion_per_robot: must be a finite number >= 0, got {congestion_per_robot!r}")
        if not (np.isfinite(congestion_growth) and congestion_growth >= 0.0):
            raise ValueError(f"congestion_growth: must be a finite number >= 0, got {congestion_growth!r}")
        if exit_rule not in EXIT_RULES:
            raise ValueError(f"exit_rule: unknown rule {exit_rule!r} (available: {', '.join(EXIT_RULES)})")
        if exit_zone_depth is None:
            exit_zone_depth = HEAD_ON_DEPTH if exit_rule == "head-on" else ZONE_DEPTH
        if not (np.isfinite(exit_zone_depth) and exit_zone_depth >= 0.0):
            raise ValueError(f"exit_zone_depth: must be a finite number >= 0, got {exit_zone_depth!r}")
        if meeting_penalty is not None and not (np.isfinite(meeting_penalty) and meeting_penalty >= 0.0):
            raise ValueError(f"meeting_penalty: must be a finite number >= 0 or None, got {meeting_penalty!r}")
        self.exit_rule = exit_rule
        for name, value in (("congestion_free", congestion_free), ("congestion_scale", congestion_scale)):
            if not (np.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name}: must be a finite number >= 0, got {value!r}")
        self.meeting_penalty = None if meeting_penalty is None else float(meeting_penalty)
        self.congestion_free = float(congestion_free)
        self.congestion_scale = float(congestion_scale)
        self.exit_zone_depth = float(exit_zone_depth)
        self.congestion_per_robot = float(congestion_per_robot)
        self.congestion_growth = float(congestion_growth)
        self.scene = scene
        self.model = model
        self.settings = settings
        self.n_objects = len(scene.objects)
        self.all_objects = (1 << self.n_objects) - 1
        self.pick_time = scene.pick_duration
        self.drop_time = scene.drop_duration
        self.stats = OracleStats()
        self._roadmaps: dict[float, Roadmap] = {}
        self._reaching: dict[int, bool] = {}
        self._objects = ObjectArrays.from_scene(scene)
        self._limits = [MotionLimits(r.max_speed, r.max_accel, r.max_jerk) for r in scene.robots]
        self._exact: dict[tuple[int, int, int], RoadmapPath | None] = {}
        self._witnesses: dict[tuple[int, int], WitnessList] = {}
        self._drives: dict[tuple[int, tuple[int, ...]], TimedPath] = {}
        self._reach_times: dict[tuple[int, tuple[int, ...], int], float] = {}
        self.exit_model = (ExitReservation.from_scene(scene, self.exit_zone_depth) if model == "vg-exit"
                            else None)
        self._passages: dict[tuple[int, tuple[int, ...]], Window | None] = {}
        self.waiting_rules = bool(waiting_rules) and self.exit_model is not None
        self.meetings = (Meetings(scene, self.pick_time, room=room_meetings, departures=self.waiting_rules)
                         if self.exit_model is not None and (room_meetings or waiting_rules) else None)
        robots = len(scene.robots)
        self._parking_bits = [sum(1 << (self.n_objects + other) for other in range(robots) if other != robot)
                              for robot in range(robots)]
        self._disk = None if cache is None else OracleCache(cache, self.cache_namespace())

    # -- the persistent cache --------------------------------------------------------

    def cache_namespace(self) -> dict[str, Any]:
        """Everything a persisted answer depends on besides its query (hashed into
        the cache's namespace, see :mod:`mrcr_ompl.oracle.cache`)."""
        from mrcr_ompl import __version__

        return {"scene": self.scene.model_dump(mode="json"), "model": self.model, "settings": self.settings,
                "gripper": GripperModel(), "limits": self._limits, "congestion_per_robot": self.congestion_per_robot,
                "congestion_growth": self.congestion_growth, "congestion_free": self.congestion_free,
                "congestion_scale": self.congestion_scale, "exit_zone_depth": self.exit_zone_depth,
                "oracle_version": ORACLE_VERSION, "package_version": __version__}

    def flush(self) -> None:
        """Write the answers queued for the on-disk cache (no-op without one)."""
        if self._disk is not None:
            self._disk.flush()

    def close(self) -> None:
        """Flush and close the on-disk cache; the in-memory caches stay usable."""
        if self._disk is not None:
            self._disk.close()
            self._disk = None

    def forget_disk_cache(self) -> None:
        """Stop reading and extending the on-disk cache, without flushing it: for a
        short-lived process forked from the one that opened it (a worker of the
        execution loop), which leaves the file and the queued rows to the parent
        (the cache never uses an inherited connection). Answers stay in memory."""
        self._disk = None

    def predicting(self, terms: PredictionTerms = PREDICTION) -> CostOracle:
        """This oracle with model ``vg-exit``'s prediction terms in place of the
        search's (:mod:`mrcr_ompl.oracle.prediction`): the same paths, drives and
        rules, sharing every cache (none of them depends on the terms), so that
        timing a plan again costs milliseconds. Other models have no such terms:
        the oracle itself."""
        if self.exit_model is None:
            return self
        predicting = copy.copy(self)
        predicting._disk = None  # the file stays this oracle's to flush and close
        predicting.congestion_per_robot = terms.per_robot
        predicting.congestion_growth = terms.growth
        predicting.congestion_free = terms.free
        predicting.congestion_scale = terms.scale(self.scene)
        predicting.meeting_penalty = terms.meeting_cost if self.meeting_penalty is not None else None
        return predicting

    def __enter__(self) -> CostOracle:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- the graph -----------------------------------------------------------------

    def roadmap(self, robot_index: int) -> Roadmap:
        """The masked visibility graph for this robot's radius (built on first use)."""
        radius = self.scene.robots[robot_index].radius
        if radius not in self._roadmaps:
            self._roadmaps[radius] = Roadmap(self.scene, radius, self.settings)
        return self._roadmaps[radius]

    def reaches(self, robot_index: int) -> bool:
        """Whether the robot's reach covers its grasp poses' standoff (a robot
        that cannot reach from any grasp pose retrieves nothing)."""
        known = self._reaching.get(robot_index)
        if known is None:
            known = reach_suffices(self.scene.robots[robot_index].reach, self.roadmap(robot_index).standoff)
            self._reaching[robot_index] = known
        return known

    def obstacle_mask(self, robot_index: int, present_objects: int) -> int:
        """The full obstacle mask a robot plans with: present objects and the other
        robots' parking spots (bits n + j)."""
        return present_objects | self._parking_bits[robot_index]

    def path(self, robot_index: int, object_index: int, present_objects: int) -> RoadmapPath | None:
        """Shortest path to a free grasp pose of the object with ``present_objects``
        (bit mask over object indices; the target is added) in the world."""
        self.stats.queries += 1
        present = self.obstacle_mask(robot_index, present_objects | (1 << object_index))
        key = (robot_index, object_index, present)
        if key in self._exact:
            self.stats.exact_hits += 1
            return self._exact[key]
        answer = self.witness(robot_index, object_index, present)[1]
        self._exact[key] = answer
        return answer

    def witness(self, robot_index: int, object_index: int, present: int) -> tuple[int, RoadmapPath | None]:
        """A witness for the full obstacle mask ``present``: a pair (W, answer) with W
        a subset of ``present`` such that ``answer`` is the shortest path in *every*
        world Q that contains W and none of ``answer.conflicts`` (None: no path in
        any world containing W)."""
        if not self.reaches(robot_index):
            return 0, None
        witnesses = self._witnesses.get((robot_index, object_index))
        if witnesses is None:
            witnesses = self._witnesses[(robot_index, object_index)] = WitnessList()
        holding = witnesses.first_holding(present)
        if holding is not None:
            self.stats.witness_hits += 1
            return holding
        if self._disk is not None:
            # Witnesses other runs found; this process's own are in memory already.
            known = {witness for witness, _ in witnesses}
            found = None
            for witness, answer in self._disk.witnesses(robot_index, object_index, known):
                witnesses.append(witness, answer)
                if found is None and holds(witness, answer, present):
                    found = witness, answer
            if found is not None:
                self.stats.witness_hits += 1
                self.stats.disk_hits += 1
                return found
        witness, answer = self._grow_witness(robot_index, object_index, present, witnesses)
        if self._disk is not None:
            self._disk.add_witness(robot_index, object_index, witness, answer)
        return witness, answer

    def _grow_witness(self, robot_index: int, object_index: int, present: int,
                      witnesses: WitnessList) -> tuple[int, RoadmapPath | None]:
        """Dijkstra on ever larger subsets of ``present``: start from the target and
        the parking spots, add the obstacles the current path runs into, until it
        runs into none. The final subset is a witness for every superset world."""
        roadmap = self.roadmap(robot_index)
        subset = self.obstacle_mask(robot_index, 1 << object_index)
        while True:
            self.stats.dijkstra_runs += 1
            answer = roadmap.shortest_path(robot_index, object_index, subset)
            if answer is None:
                witnesses.append(subset, None)
                return subset, None
            in_the_way = answer.conflicts & present
            if not in_the_way:
                witnesses.append(subset, answer)
                return subset, answer
            subset |= in_the_way

    def drive(self, robot_index: int, path: RoadmapPath) -> TimedPath:
        """The time-parameterized drive along ``path`` (rest to rest), cached."""
        key = (robot_index, path.nodes)
        timed = self._drives.get(key)
        if timed is None and self._disk is not None:
            timed = self._disk.drive(robot_index, path.nodes)
            if timed is not None:
                self.stats.disk_hits += 1
                self._drives[key] = timed
        if timed is None:
            self.stats.timings += 1
            timed = time_parameterize(path.waypoints, self._limits[robot_index],
                                      corner_tolerance=self.settings.corner_tolerance)
            self._drives[key] = timed
            if self._disk is not None:
                self._disk.add_drive(robot_index, path.nodes, timed)
        return timed

    def drive_lower_bound(self, robot_index: int, path: RoadmapPath) -> float:
        """A proven lower bound (s) on :meth:`drive` without timing the path.

        Filleting a corner of deflection phi with a cut of at most c shortens the
        path by at most c (2 tan(phi/2) - phi) / (sec(phi/2) - 1); no rest-to-rest
        motion along a path of length L with |v| <= v and |a| <= a is faster than
        the bang-bang profile, L/v + v/a (or 2 sqrt(L/a) when it never cruises).
        """
        waypoints = path.waypoints
        legs = np.diff(waypoints, axis=0)
        length = float(np.linalg.norm(legs, axis=1).sum())
        if len(legs) > 1:
            first, second = legs[:-1], legs[1:]
            norms = np.linalg.norm(first, axis=1) * np.linalg.norm(second, axis=1)
            cosine = np.clip((first * second).sum(axis=1) / np.maximum(norms, 1e-300), -1.0, 1.0)
            half = np.arccos(cosine) / 2
            with np.errstate(divide="ignore", invalid="ignore"):
                saving = self.settings.corner_tolerance * (2 * np.tan(half) - 2 * half) / (1 / np.cos(half) - 1)
            # Tiny deflections save nothing (the limit of the ratio is 0); a
            # reversal could save everything: bound it by the legs themselves.
            saving = np.where(half > 1e-6, saving, 0.0)
            saving = np.minimum(np.nan_to_num(saving, nan=np.inf, posinf=np.inf), np.minimum(
                np.linalg.norm(first, axis=1), np.linalg.norm(second, axis=1)))
            length = max(0.0, length - float(saving.sum()))
        limits = self._limits[robot_index]
        speed, accel = limits.max_speed, limits.max_accel
        if length >= speed * speed / accel:
            return length / speed + speed / accel
        return 2.0 * float(np.sqrt(length / accel))

    def trip_duration(self, robot_index: int, path: RoadmapPath) -> float:
        """Seconds of a whole trip along ``path``: out, pick, back, drop."""
        return 2 * self.drive(robot_index, path).duration + self.pick_time + self.drop_time

    def time_to_reach(self, robot_index: int, path: RoadmapPath, object_index: int) -> float:
        """Seconds after departure by which the object must be gone: when the robot
        first comes near its footprint (within its radius plus
        :data:`LOOKAHEAD_CLEARANCE`), and at the latest when the pick begins (the
        object may spoil the grasp itself, e.g. a tall neighbour of the fingers)."""
        key = (robot_index, path.nodes, object_index)
        if key not in self._reach_times:
            drive = self.drive(robot_index, path)
            limit = self.scene.robots[robot_index].radius + LOOKAHEAD_CLEARANCE
            distances = self._objects.distances(drive.xy)[:, object_index]
            near = np.flatnonzero(distances < limit)
            # Coming near between two samples is covered by starting one sample early.
            self._reach_times[key] = float(drive.t[max(near[0] - 1, 0)]) if near.size else drive.duration
        return self._reach_times[key]

    # -- retrievals ----------------------------------------------------------------

    def retrieval(self, robot_index: int, object_index: int, present_objects: int, start_time: float,
                  in_flight: tuple[tuple[int, float], ...] = (), lookahead: bool = False,
                  booked: tuple[Window, ...] = (), busy: tuple[Window, ...] | None = None,
                  under_way: tuple[TripUnderWay, ...] = ()) -> Retrieval | None:
        """The earliest-ending trip for the object, leaving no earlier than ``start_time``.

        Parameters
        ----------
        present_objects
            Objects in the world at ``start_time`` (bit mask), including those in flight.
        in_flight
            (object index, lift time in s) of objects other robots will lift after
            ``start_time``.
        lookahead
            Whether objects in flight may count as gone from their lift time.
        booked
            Exit passages (absolute intervals, s) other robots have booked; used
            by model ``vg-exit`` only.
        busy
            The other robots' trips (absolute (departure, end) intervals, s) that
            are not over at ``start_time``, inside a schedule: model ``vg-exit``
            then stretches the drives by congestion (None: the trip is timed
            without congestion, as by the name-based API).
        under_way
            The other robots' trips not over at ``start_time``: model
            ``vg-exit`` keeps the departure clear of meetings with them in the
            room (:mod:`mrcr_ompl.oracle.meetings`).

        Returns
        -------
        Retrieval or None
            None when the object is not accessible in this world (with lookahead:
            not even once the objects in flight are gone).
        """
        best: Retrieval | None = None
        pending = _pending(present_objects, in_flight, object_index)
        for path, needed in self.retrieval_paths(robot_index, object_index, present_objects, in_flight, lookahead):
            departure = start_time
            waited = []
            for flying_index, lift in in_flight:
                if needed >> flying_index & 1:
                    waited.append(flying_index)
                    departure = max(departure, lift - self.time_to_reach(robot_index, path, flying_index))
            candidate = self._make_retrieval(robot_index, object_index, path, departure, tuple(waited), booked,
                                             busy, pending, under_way)
            if best is None or candidate.end < best.end - 1e-9:
                best = candidate
        return best

    def retrieval_paths(self, robot_index: int, object_index: int, present_objects: int,
                        in_flight: tuple[tuple[int, float], ...], lookahead: bool) -> list[tuple[RoadmapPath, int]]:
        """The paths :meth:`retrieval` chooses between, each with the mask of objects
        in flight it needs gone: the path in the world as it is and, with lookahead,
        the path in the world without the objects in flight (when it differs)."""
        options = []
        path = self.path(robot_index, object_index, present_objects)
        if path is not None:
            options.append((path, 0))
        if lookahead and in_flight:
            flying = 0
            for flying_index, _ in in_flight:
                flying |= 1 << flying_index
            optimistic = self.path(robot_index, object_index, present_objects & ~flying)
            if optimistic is not None and optimistic.conflicts & flying:
                options.append((optimistic, optimistic.conflicts & flying))
        return options

    def retrieval_end_bound(self, robot_index: int, object_index: int, present_objects: int, start_time: float,
                            in_flight: tuple[tuple[int, float], ...] = (), lookahead: bool = False) -> float:
        """A lower bound (s) on ``retrieval(...).end`` that times no path: the same
        candidate paths, each with :meth:`drive_lower_bound`; ``inf`` when
        :meth:`retrieval` would return None."""
        fixed = self.pick_time + self.drop_time
        return min((start_time + 2 * self.drive_lower_bound(robot_index, path) + fixed
                    for path, _ in self.retrieval_paths(robot_index, object_index, present_objects, in_flight,
                                                        lookahead)), default=float("inf"))

    def retrieval_end_floor(self, robot_index: int, object_index: int, present_objects: int, start_time: float,
                            in_flight: tuple[tuple[int, float], ...] = (), lookahead: bool = False,
                            stretched: bool = False) -> float:
        """A lower bound (s) on ``retrieval(...).end``, tighter than
        :meth:`retrieval_end_bound` and as cheap once the paths are timed.

        Each candidate path's drive is its timed drive when the oracle has timed
        it (else :meth:`drive_lower_bound`). With ``stretched`` (the retrieval
        will be given ``busy``, model ``vg-exit``) the drives are stretched by
        the least congestion stretch :func:`congestion_stretch` can give: the
        robots on a trip during it are at least the ``pending`` objects, at
        most the other robots, and the stretch grows with them. The departure
        is at least ``start_time``, exit rules and meetings only delay it, and
        a meeting's penalty only adds, so the bound holds for every term of
        :meth:`_make_retrieval`. ``inf`` exactly when :meth:`retrieval` would
        return None.
        """
        stretch = 1.0
        if stretched and self.exit_model is not None:
            pending = _pending(present_objects, in_flight, object_index)
            concurrent = min(float(len(self.scene.robots) - 1), float(pending))
            if concurrent > 0:
                stretch = stretch_of(concurrent, self.congestion_per_robot, self.congestion_growth,
                                     self.congestion_free, self.congestion_scale)
        fixed = self.pick_time + self.drop_time
        best = float("inf")
        for path, _ in self.retrieval_paths(robot_index, object_index, present_objects, in_flight, lookahead):
            timed = self._drives.get((robot_index, path.nodes))
            drive = timed.duration if timed is not None else self.drive_lower_bound(robot_index, path)
            best = min(best, start_time + 2 * drive * stretch + fixed)
        return best

    def _make_retrieval(self, robot_index: int, object_index: int, path: RoadmapPath, departure: float,
                        waited_for: tuple[int, ...], booked: tuple[Window, ...] = (),
                        busy: tuple[Window, ...] | None = None, pending: int = 0,
                        under_way: tuple[TripUnderWay, ...] = ()) -> Retrieval:
        drive = self.drive(robot_index, path)
        passages: tuple[Window, ...] = ()
        stretch = 1.0
        lost = 0.0
        if self.exit_model is not None:
            exit_model = self.exit_model
            if busy is not None:
                nominal = (departure, departure + self.trip_duration(robot_index, path))
                stretch = congestion_stretch(nominal, busy, pending, len(self.scene.robots) - 1,
                                             self.congestion_per_robot, self.congestion_growth,
                                             self.congestion_free, self.congestion_scale)
            fit: Callable[[float], float]
            if self.exit_rule == "head-on":
                window = self._passage(robot_index, path)
                if window is None:
                    windows: list[Window] = []
                    fit = float
                else:
                    inbound, home = exit_model.inbound_and_home(window, drive.duration, self.pick_time, stretch)
                    windows = [home]

                    def fit(time: float) -> float:
                        return exit_model.earliest_head_on(time, inbound, booked)
            else:
                windows = self.passage_windows(robot_index, path, stretch)

                def fit(time: float) -> float:
                    return exit_model.earliest_departure(time, windows, booked)
            departure = fit(departure)
            if self.meetings is not None and under_way:
                departure, lost = self._clear_of_meetings(robot_index, path, drive, stretch, departure, fit,
                                                          under_way)
            passages = tuple((departure + start, departure + end) for start, end in windows)
        drive_time = drive.duration * stretch
        lift = departure + drive_time + self.pick_time
        end = lift + drive_time + self.drop_time + lost
        return Retrieval(robot_index, object_index, departure, lift, end, path, drive, waited_for, passages, stretch)

    def _clear_of_meetings(self, robot_index: int, path: RoadmapPath, drive: TimedPath, stretch: float,
                           departure: float, fit: Callable[[float], float],
                           under_way: tuple[TripUnderWay, ...]) -> tuple[float, float]:
        """The earliest departure at or after ``departure`` (s) that meets none of the
        trips ``under_way`` and still fits the exit rule (``fit``: the earliest
        departure at or after a time that it allows), and the seconds the trip
        loses in the meetings it does not wait for (with a ``meeting_penalty``,
        room meetings cost that much each instead of holding the departure)."""
        assert self.meetings is not None
        mine = (robot_index, path.nodes, self.meetings.shape(robot_index, path.nodes, drive), stretch)
        penalised = self.meeting_penalty is not None
        forbidden = []
        meetings = []
        for other in under_way:
            other_drive = self._drives.get((other.robot_index, other.nodes))
            if other_drive is None:  # not a trip this oracle timed
                continue
            theirs = (other.robot_index, other.nodes,
                      self.meetings.shape(other.robot_index, other.nodes, other_drive), other.stretch)
            intervals = self.meetings.forbidden(mine, theirs, room=not penalised)
            if intervals:
                forbidden.append((other.departure, intervals))
            if penalised:
                met = self.meetings.forbidden(mine, theirs, departures=False)
                if met:
                    meetings.append((other.departure, met))
        if forbidden:
            while True:
                cleared = earliest_clear(departure, forbidden)
                fitted = fit(cleared)
                if fitted <= cleared:
                    departure = cleared
                    break
                departure = fitted
        lost = 0.0
        if meetings and self.meeting_penalty:
            met_trips = sum(any(low < departure - other_departure < high for low, high in intervals)
                            for other_departure, intervals in meetings)
            lost = self.meeting_penalty * met_trips
        return departure, lost

    def _passage(self, robot_index: int, path: RoadmapPath) -> Window | None:
        """When the drive out along ``path`` is in the exit zone, relative to its
        start (s), or None (cached per path)."""
        assert self.exit_model is not None
        key = (robot_index, path.nodes)
        if key not in self._passages:
            self._passages[key] = self.exit_model.passage(self.drive(robot_index, path),
                                                          self.scene.robots[robot_index].radius)
        return self._passages[key]

    def passage_windows(self, robot_index: int, path: RoadmapPath, stretch: float = 1.0) -> list[Window]:
        """The trip's exit passages relative to its departure (s): in on the drive
        out, and the mirror image on the drive back, with the drive times
        multiplied by the congestion ``stretch``; one passage through the pick
        when the grasp pose is in the exit zone (model ``vg-exit``,
        :meth:`~mrcr_ompl.oracle.exit_reservation.ExitReservation.trip_windows`)."""
        if self.exit_model is None:
            raise ValueError(f"passage_windows: model {self.model!r} has no exit reservation; only 'vg-exit' has")
        return self.exit_model.trip_windows(self._passage(robot_index, path), self.drive(robot_index, path).duration,
                                            self.pick_time, stretch)

    # -- the public, name-based API --------------------------------------------------

    def initial_world(self) -> WorldState:
        """Every object present, every robot parked and free at t = 0."""
        return WorldState(frozenset(o.name for o in self.scene.objects),
                          {r.name: RobotCommitment() for r in self.scene.robots})

    def _decode(self, world: WorldState, robot: str) -> tuple[int, int, float, tuple[tuple[int, float], ...]]:
        """The world as the index-based methods take it, for ``robot``'s next trip:
        its index, the mask of objects in the world when it may leave (those
        not taken, and those others will lift later), that time, and the
        objects in flight with their lift times."""
        robot_index = self.scene.robot_index(robot)
        for name in world.robots:
            self.scene.robot_index(name)
        present = 0
        for name in world.present:
            present |= 1 << self.scene.object_index(name)
        commitment = world.robots.get(robot, RobotCommitment(world.time))
        start = max(world.time, commitment.ready_time)
        in_flight = tuple(
            (self.scene.object_index(other.lifting), float(other.lift_time))
            for name, other in world.robots.items()
            if name != robot and other.lifting is not None and other.lift_time is not None and other.lift_time > start
        )
        for object_index, _ in in_flight:
            present |= 1 << object_index  # an obstacle until it is lifted
        return robot_index, present, start, in_flight

    def _check_candidate(self, world: WorldState, robot: str, scene_object: str) -> None:
        """Refuse an object that is not waiting in ``world`` (unknown, taken by
        another robot, or already gone), naming the objects that are."""
        self.scene.robot_index(robot)
        self.scene.object_index(scene_object)
        if scene_object not in world.present:
            waiting = [o.name for o in self.scene.objects if o.name in world.present]
            taken = [name for name, c in world.robots.items() if c.lifting == scene_object]
            why = f"robot {taken[0]} has taken it" if taken else "it is gone"
            raise BadInput(f"object {scene_object!r} is not present in the world ({why}; present: "
                           f"{', '.join(waiting) or 'none'})")

    def query(self, robot: str, scene_object: str, world: WorldState, lookahead: bool = False) -> Retrieval | None:
        """The retrieval of ``scene_object`` by ``robot`` from ``world``, or None
        when the object is not accessible.

        Raises
        ------
        mrcr_ompl.errors.BadInput
            An unknown robot or object (the message lists the valid names), or
            an object that is not present in ``world``.
        """
        self._check_candidate(world, robot, scene_object)
        robot_index, present, start, in_flight = self._decode(world, robot)
        object_index = self.scene.object_index(scene_object)
        return self.retrieval(robot_index, object_index, present, start, in_flight, lookahead)

    def apply(self, world: WorldState, robot: str, scene_object: str, lookahead: bool = False) -> WorldState:
        """The world after ``robot`` retrieves ``scene_object``; ``world`` is unchanged.

        In the next world the object is gone from ``present``, the robot is
        committed to the trip (free again at its end, lifting the object at
        the end of its pick) and ``time`` is when the robot decided to go:
        ``max(world.time, its ready time)``. This is the scheduling model every
        task planner searches (:mod:`mrcr_ompl.task.schedule`): decisions never
        go back in time; without lookahead a robot whose object is blocked by
        objects in flight waits for their lift; with lookahead it may leave
        early enough to arrive just after it. The makespan of a finished world
        (``world.finished``) is ``world.makespan``.

        Parameters
        ----------
        world
            The world the decision is taken in.
        robot
            The robot that goes.
        scene_object
            The object it retrieves; must be in ``world.present``.
        lookahead
            Whether objects other robots are about to lift count as gone from
            their lift time.

        Returns
        -------
        WorldState
            The next world.

        Raises
        ------
        mrcr_ompl.errors.BadInput
            An unknown robot or object (the message lists the valid names), an
            object not present, or one the robot cannot retrieve from this
            world even after every lift in flight.
        """
        from mrcr_ompl.task.schedule import plan_retrieval

        self._check_candidate(world, robot, scene_object)
        robot_index, present, decision_time, in_flight = self._decode(world, robot)
        object_index = self.scene.object_index(scene_object)
        flying = sum(1 << flying_index for flying_index, _ in in_flight)
        others = [c for name, c in world.robots.items() if name != robot]
        booked = tuple(passage for c in others for passage in c.passages if passage[1] > decision_time)
        busy = tuple((c.departure, c.ready_time) for c in others
                     if c.departure is not None and c.ready_time > decision_time)
        under_way = tuple(TripUnderWay(self.scene.robot_index(name), c.route, c.departure, c.stretch)
                          for name, c in world.robots.items()
                          if name != robot and c.route and c.departure is not None and c.ready_time > decision_time)
        retrieval = plan_retrieval(self, present & ~flying, in_flight, robot_index, object_index, decision_time,
                                   lookahead, booked, busy, under_way)
        if retrieval is None:
            accessible = self.accessible_objects(robot, world, lookahead)
            raise BadInput(f"robot {robot} cannot retrieve object {scene_object!r} from this world"
                           f"{'' if lookahead else ' (without lookahead)'}, not even after the lifts in flight; "
                           f"it can retrieve: {', '.join(accessible) or 'none'}")
        robots = {name: _settled(commitment, decision_time) for name, commitment in world.robots.items()}
        robots[robot] = RobotCommitment(retrieval.end, scene_object, retrieval.lift, retrieval.departure,
                                        retrieval.passages, retrieval.path.nodes, retrieval.stretch)
        return WorldState(world.present - {scene_object}, robots, decision_time)

    def accessible(self, robot: str, scene_object: str, world: WorldState, lookahead: bool = False) -> bool:
        """Whether the robot can grasp the object in this world (a free, reachable base
        pose beside it and a top grasp that misses its neighbours)."""
        return self.query(robot, scene_object, world, lookahead) is not None

    def accessible_objects(self, robot: str, world: WorldState, lookahead: bool = False) -> list[str]:
        """Names of the present objects the robot can retrieve, in scene order."""
        in_flight = {c.lifting for name, c in world.robots.items() if name != robot and c.lifting}
        return [o.name for o in self.scene.objects
                if o.name in world.present and o.name not in in_flight
                and self.accessible(robot, o.name, world, lookahead)]

    def retrieval_time(self, robot: str, scene_object: str, world: WorldState, lookahead: bool = False) -> float:
        """Seconds from ``world.time`` to the end of the drop; ``inf`` if inaccessible."""
        retrieval = self.query(robot, scene_object, world, lookahead)
        return float("inf") if retrieval is None else retrieval.end - world.time

    def trajectory(self, robot: str, scene_object: str, world: WorldState,
                   lookahead: bool = False) -> tuple[np.ndarray, np.ndarray] | None:
        """The retrieval's timed trajectory as (t, xy): absolute times (s) and
        positions (m), from departure to the end of the drop; None if inaccessible."""
        retrieval = self.query(robot, scene_object, world, lookahead)
        if retrieval is None:
            return None
        return trip_samples(retrieval, self.pick_time, self.drop_time)


def _settled(commitment: RobotCommitment, time: float) -> RobotCommitment:
    """The commitment as far as decisions from ``time`` (s) on can see it: a lift
    before then is over, and so are an exit booking and a trip that ended. Equal
    futures then make equal (and equally hashed) worlds."""
    lifted = commitment.lift_time is not None and commitment.lift_time <= time
    over = commitment.ready_time <= time
    return RobotCommitment(commitment.ready_time,
                           None if lifted else commitment.lifting, None if lifted else commitment.lift_time,
                           None if over else commitment.departure,
                           tuple(passage for passage in commitment.passages if passage[1] > time),
                           () if over else commitment.route, 1.0 if over else commitment.stretch)


def _pending(present_objects: int, in_flight: tuple[tuple[int, float], ...], object_index: int) -> int:
    """Objects in the world that nobody has taken, besides ``object_index``: a
    list schedule starts their trips during this one (the congestion stretch's
    ``pending``, which the trip's floor must count the same way)."""
    flying = sum(1 << flying_index for flying_index, _ in in_flight)
    return (present_objects & ~flying & ~(1 << object_index)).bit_count()
