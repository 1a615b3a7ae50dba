"""Figures of scenes and plans, drawn with matplotlib's Figure API (no pyplot).

Every function takes a :class:`~mrcr_ompl.plan_format.Plan` or its parsed
``mrcr-plan/1`` dict, draws into the caller's ``Axes`` when given ``ax=`` (or a
new figure), writes a file when given one (the suffix picks the format: ``.png``,
``.pdf`` with TrueType fonts embedded, ``.svg``; ``.gif`` or ``.mp4`` for
animations), and takes ``style="screen"`` or ``style="paper"`` (serif, print
sizes, single- and double-column widths). Lengths are in metres, times in s.

- :func:`plot_scene`, :func:`draw_scene`: a scene (:mod:`.scenery`);
- :func:`plot_plan`: a snapshot of a plan (:mod:`.snapshot`);
- :func:`plot_spacetime`: distance from the exit against time (:mod:`.spacetime`);
- :func:`plot_profiles`: speed and acceleration against the limits (:mod:`.profile`);
- :func:`animate_plan`: an animation (:mod:`.animation`).

Labels are placed without overlapping (:mod:`.labels`). pyplot is never
imported, so drawing needs no GUI backend and never touches the user's
interactive session; global ``rcParams`` are left as they were.
"""

from mrcr_ompl.plot.animation import ANIMATION_DPI, ANIMATION_FORMATS, AnimationSummary, animate_plan
from mrcr_ompl.plot.output import FIGURE_FORMATS, PNG_DPI
from mrcr_ompl.plot.plan_data import PlanLike, moving_snapshot_times, robot_colour
from mrcr_ompl.plot.profile import ProfileFigure, ProfilePeaks, kinematic_profiles, plot_profiles
from mrcr_ompl.plot.scenery import draw_scene, plot_scene
from mrcr_ompl.plot.snapshot import plot_plan
from mrcr_ompl.plot.spacetime import ExitOccupancy, exit_frame, plot_spacetime
from mrcr_ompl.plot.style import COLUMN_WIDTHS, STYLES, FigureStyle, get_style

__all__ = [
    "ANIMATION_DPI", "ANIMATION_FORMATS", "COLUMN_WIDTHS", "FIGURE_FORMATS", "PNG_DPI", "STYLES",
    "AnimationSummary", "ExitOccupancy", "FigureStyle", "PlanLike", "ProfileFigure", "ProfilePeaks",
    "animate_plan", "draw_scene", "exit_frame", "get_style", "kinematic_profiles", "moving_snapshot_times",
    "plot_plan", "plot_profiles", "plot_scene", "plot_spacetime", "robot_colour",
]
