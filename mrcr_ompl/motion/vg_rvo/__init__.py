"""VG-RVO: robots drive concurrently on visibility-graph guidance, ORCA keeps them apart.

Every robot works through its own objects in the order of the task plan. It
follows the visibility-graph polyline its path source gives it, aiming each step
at the furthest waypoint of the polyline it can still see, with a preferred
speed that lets it stop at the end of its path. Near other robots the preferred
velocities go through ORCA (Optimal Reciprocal Collision Avoidance; van den Berg,
Guy, Lin, Manocha, "Reciprocal n-Body Collision Avoidance", ISRR 2011) as bound
by pyrvo (RVO2). ORCA's output is only a proposal; five rules, each stated in
full in the module that implements it, make the motion safe and keep it going:

1. **Limits**: the change of velocity per step and the speed are clamped
   (:mod:`~mrcr_ompl.motion.vg_rvo.safety`).
2. **Safety layer** (braking invariant): a step is committed only if the robot
   could still brake to a stop without contact, so the simulation can slow down
   or stop but never collides (:mod:`~mrcr_ompl.motion.vg_rvo.safety`).
3. **Waiting at the depot**: robots leave their parking spots one after another
   (:mod:`~mrcr_ompl.motion.vg_rvo.departures`).
4. **Stalls** are detected and resolved by priority, yielding and sideways
   pushes, or end the run as STUCK (:mod:`~mrcr_ompl.motion.vg_rvo.stalls`).
5. **Another run** with another obstacle time horizon when one ends STUCK or
   TIMEOUT (:mod:`~mrcr_ompl.motion.vg_rvo.runs`).

The package, one module per concern:

- :mod:`~mrcr_ompl.motion.vg_rvo.settings`: the tuning constants,
  :class:`VgRvoSettings` and :class:`VgRvoStatus`;
- :mod:`~mrcr_ompl.motion.vg_rvo.state`: the robots' phases and state, and the
  world every concern reads (walls, objects present, standing robots, the
  visibility test);
- :mod:`~mrcr_ompl.motion.vg_rvo.guidance`: path following, holds before awaited
  objects, yielding and rejoining;
- :mod:`~mrcr_ompl.motion.vg_rvo.departures`: when a parked robot may leave, and
  the :class:`PathSource` it asks for its path;
- :mod:`~mrcr_ompl.motion.vg_rvo.orca`: the ORCA set-up;
- :mod:`~mrcr_ompl.motion.vg_rvo.safety`: the limits and the safety layer;
- :mod:`~mrcr_ompl.motion.vg_rvo.stalls`: stall detection and resolution;
- :mod:`~mrcr_ompl.motion.vg_rvo.simulation`: the loop (:class:`VgRvoSimulation`);
- :mod:`~mrcr_ompl.motion.vg_rvo.transit`: the query mode (:class:`TransitSimulation`),
  which answers a multi-robot motion query of :mod:`mrcr_ompl.coupled`;
- :mod:`~mrcr_ompl.motion.vg_rvo.runs`: :func:`simulate` and
  :func:`simulate_transit`, with the retry rule.

The package knows neither the cost oracle nor the task planners: the executor of
:mod:`mrcr_ompl.execution.concurrent` hands it a path source (a
:class:`~mrcr_ompl.oracle.CostOracle`) and each robot's queue of objects from a
task plan, and turns a solved simulation into a plan.

Units: metres, seconds, radians.
"""

from mrcr_ompl.motion.vg_rvo.departures import PathSource
from mrcr_ompl.motion.vg_rvo.runs import SimulationRun, simulate, simulate_transit
from mrcr_ompl.motion.vg_rvo.settings import ARRIVAL_TOLERANCE, VgRvoSettings, VgRvoStatus
from mrcr_ompl.motion.vg_rvo.simulation import VgRvoSimulation
from mrcr_ompl.motion.vg_rvo.state import QueuedTrip, free_space_walls
from mrcr_ompl.motion.vg_rvo.transit import TransitSimulation

__all__ = ["ARRIVAL_TOLERANCE", "PathSource", "QueuedTrip", "SimulationRun", "TransitSimulation", "VgRvoSettings",
           "VgRvoSimulation", "VgRvoStatus", "free_space_walls", "simulate", "simulate_transit"]
