"""Naming coupled planners: a built-in name, or a preset file that tunes one.

A planner may be named by a built-in name (:func:`mrcr_ompl.coupled.planners.
coupled_planner_names`), by the path of a preset file (JSON, e.g. in
``planners/``), or by the name of a preset that ships with the package
(``rrtconnect-short-range``, or ``planners/rrtconnect-short-range.json`` from a
folder that has no such file; :func:`mrcr_ompl.bundled.preset_names`)::

    {"planner": "ompl-rrtconnect", "name": "rrtconnect-short-range", "params": {"range": 0.5}}

``planner`` (required) is a built-in name; ``name`` (optional, default the
built-in name) is the display name: it becomes ``geometric_<name>`` in the logs
and the database of ``mrcr compare`` and must be unique within one comparison;
``params`` (optional) are planner parameters, checked when the preset is read
(:func:`~mrcr_ompl.coupled.planners.validate_params`: a bad one is refused
naming the file and ``params.<name>``, before any run) and passed to
:func:`~mrcr_ompl.coupled.planners.solve`. Unknown fields are refused. In a
comparison the parameters are the planner's ``params.<name> = <JSON value>``
common properties in the logs, hence its ``plannerConfigs.settings`` in the
database, and they are part of the setup digest that decides whether a run is
taken from the journal. The format and every planner's parameters:
docs/planner-presets.md.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from mrcr_ompl.documents import DocumentError


class PresetError(DocumentError):
    """A planner name that is neither built in nor a valid preset file; the
    message names the option, the file and the field."""


@dataclass(frozen=True)
class PlannerChoice:
    """A planner as a comparison runs it.

    Attributes
    ----------
    label
        Display name; ``geometric_<label>`` in logs and the database.
    planner
        Built-in name handed to :func:`mrcr_ompl.coupled.planners.solve`.
    params
        Planner parameters from a preset (empty for a built-in name).
    preset
        The preset file, or None for a built-in name.
    """

    label: str
    planner: str
    params: Mapping[str, Any] = field(default_factory=dict)
    preset: str | None = None

    @property
    def ompl_name(self) -> str:
        """The planner's name as ``ompl::tools::Benchmark`` writes it."""
        return f"geometric_{self.label}"


class PlannerPreset(BaseModel):
    """The JSON document of a planner preset file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    planner: str
    #: Display name: no spaces or characters the benchmark log format uses as separators.
    name: str | None = Field(default=None, min_length=1, max_length=200, pattern=r"^[^\s;,=|]+$")
    params: dict[str, Any] = Field(default_factory=dict)


def resolve_planner(name: str) -> PlannerChoice:
    """A built-in planner name or a preset file path as a :class:`PlannerChoice`.

    Parameters
    ----------
    name
        A name of :func:`~mrcr_ompl.coupled.planners.coupled_planner_names`,
        the path of a preset ``.json`` file, or the name of a bundled preset
        (:func:`mrcr_ompl.bundled.preset_names`; a file of that path wins).

    Raises
    ------
    PresetError
        Naming ``--planners``, the file and the bad field.
    """
    # Workers unpickle a PlannerChoice before they arm their guard: the planning
    # stack is imported only when a name is resolved.
    from mrcr_ompl.bundled import preset_names, preset_path
    from mrcr_ompl.coupled.planners import coupled_planner_names, validate_params
    from mrcr_ompl.documents import describe_validation_error, read_json_document

    builtins = coupled_planner_names()
    if name in builtins:
        return PlannerChoice(name, name)
    path = Path(name)
    if not path.exists():
        try:
            path = preset_path(name)
        except KeyError:
            if path.suffix.lower() != ".json":
                raise PresetError(f"--planners: unknown planner {name!r} (built-in: {', '.join(builtins)}; "
                                  f"bundled presets: {', '.join(preset_names())}; or the path of a preset "
                                  ".json file)") from None

    try:
        document = read_json_document(path, "planner preset")
    except DocumentError as error:
        raise PresetError(f"--planners {name}: {error.reason}") from None
    try:
        preset = PlannerPreset.model_validate(document)
    except ValidationError as error:
        raise PresetError(f"--planners {name}: {describe_validation_error(error)}") from None
    if preset.planner not in builtins:
        raise PresetError(f"--planners {name}: planner: unknown planner {preset.planner!r} "
                          f"(built-in: {', '.join(builtins)})")
    try:
        params = validate_params(preset.planner, preset.params)
    except ValueError as error:
        raise PresetError(f"--planners {name}: {error}") from None
    return PlannerChoice(preset.name or preset.planner, preset.planner, params, str(path))


def resolve_planners(names: Iterable[str]) -> list[PlannerChoice]:
    """Resolve every name (see :func:`resolve_planner`).

    Raises
    ------
    PresetError
        If a name does not resolve, two share a display name, or there are none.
    """
    choices: list[PlannerChoice] = []
    for name in names:
        choice = resolve_planner(name)
        if any(other.label == choice.label for other in choices):
            raise PresetError(f"--planners {name}: the display name {choice.label!r} is used twice")
        choices.append(choice)
    if not choices:
        raise PresetError("--planners: give at least one planner")
    return choices
