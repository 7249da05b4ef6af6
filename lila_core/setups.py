"""Setups: YAML files composed with ``extends``, overridden with ``--set``, validated against the registries.

Every problem becomes one line naming its field path; :class:`ConfigError` carries them all.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, get_args

import yaml
from pydantic import BaseModel, ConfigDict, Field, SecretStr, ValidationError

from .controller import Controller
from .errors import ConfigError
from .inputs import InputDevice
from .plugins import SINGULAR, Component, Registry
from .safety import SafetyConfig

if TYPE_CHECKING:
    from .grounding import Grounding

#: section -> registry kind; ``robot.scene`` names a scene, the rest of ``robot`` configures the robot
SECTIONS = {"robot": "robots", "input": "inputs", "controller": "controllers", "grounding": "groundings",
            "ui": "displays"}
#: sections a setup may leave out (a grounding is chosen for a controller that needs one, a display for a
#: device that needs one)
OPTIONAL = ("grounding", "ui")
#: ``ui.type`` that turns every display off but the terminal's status line
NO_DISPLAY = "none"
TOP_LEVEL = ("extends", *SECTIONS, "safety", "log", "session")


class LogConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    dir: Path | None = Field(None, description="session folder; default runs/session-<time>")
    pictures: bool = Field(True, description="write pictures of the session when the robot can render")
    picture_every_s: float = Field(1.0, gt=0, le=60, description="session time between camera frames")


class SessionConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    steps: int | None = Field(None, gt=0, description="stop after this many control steps")
    duration_s: float | None = Field(None, gt=0, description="stop after this much session time")
    fast: bool = Field(False, description="simulated time, as fast as the machine allows")
    instruction: str | None = Field(None, description="the first instruction, grounded before the loop starts")
    task: str | None = Field(None, description="the scene task to score when no instruction is grounded")
    seed: int | None = Field(None, description="seed for the scene and the robot's reset noise")
    stop_on_complete: bool = Field(False, description="end the session when the scene scores complete")
    console: bool | None = Field(None, description="read instructions typed on stdin during the session "
                                                   "(default: when stdin is a terminal and the input is not)")


@dataclass
class Section:
    """A component chosen in a setup, with its validated config."""

    component: Component
    config: BaseModel

    def build(self) -> Any:
        return self.component.build(self.config)


@dataclass
class Setup:
    robot: Section
    scene: Section | None
    input: Section
    controller: Section
    grounding: Section | None
    safety: SafetyConfig
    log: LogConfig
    session: SessionConfig
    data: dict[str, Any]
    #: the display (``ui:``), or None: the runner shows a person's session in the terminal
    ui: Section | None = None
    #: ``ui.type: none``: no display but the terminal's status line (never the page a device may bring)
    ui_off: bool = False

    def recorded(self) -> dict[str, Any]:
        """The setup as the session folder keeps it: every field a component declares secret (pydantic's
        ``SecretStr``, e.g. the page's ``ui.token``) written as ``<set>``, never its value."""
        out = copy.deepcopy(self.data)
        placed = {"robot": self.robot, "input": self.input, "controller": self.controller,
                  "grounding": self.grounding, "ui": self.ui}
        for name, section in placed.items():
            body = out.get(name)
            if section is None or not isinstance(body, dict):
                continue
            for field, info in type(section.config).model_fields.items():
                if body.get(field) is not None and _is_secret(info.annotation):
                    body[field] = "<set>"
        return out


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such setup file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError(f"{path}{where}: malformed YAML: {problem}") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: a setup must be a mapping of sections, got {type(data).__name__}")
    return data


#: the one component a setup may name by its type alone (``robot.scene: breakfast``): settings given to it later
#: (``--set robot.scene.randomize=0.04``, a file that extends it) are added to that type
NAMED_ALONE = ("robot", "scene")


def deep_merge(base: dict[str, Any], over: dict[str, Any], at: tuple[str, ...] = ()) -> dict[str, Any]:
    """``over`` wins; mappings merge key by key, a changed component ``type`` replaces its whole section, and
    settings given to a scene named by its type alone are added to it (``NAMED_ALONE``)."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        old, path = out.get(key), (*at, key)
        if isinstance(old, dict) and isinstance(value, dict) and not _type_changes(old, value):
            out[key] = deep_merge(old, value, path)
        elif path == NAMED_ALONE and isinstance(old, str) and isinstance(value, dict) and "type" not in value:
            out[key] = deep_merge({"type": old}, value, path)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _type_changes(old: dict[str, Any], new: dict[str, Any]) -> bool:
    return "type" in new and "type" in old and new["type"] != old["type"]


#: the private key of a loaded setup that remembers which file stated each ``section.key`` (its folder)
ORIGINS = "_origins"


def _origins(data: dict[str, Any], folder: Path) -> dict[str, str]:
    return {f"{section}.{key}": str(folder) for section, body in data.items() if isinstance(body, dict)
            for key in body}


def load_file(path: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """Read a setup and everything it ``extends`` (relative to the file), deep-merged.

    Path fields are resolved later against the folder of the file that states them (see :func:`build`)."""
    path = Path(path)
    resolved = path.resolve()
    if resolved in _chain:
        raise ConfigError(f"{path}: extends itself through {' -> '.join(p.name for p in _chain)}")
    data = _read_yaml(path)
    parents = data.pop("extends", None)
    data[ORIGINS] = _origins(data, resolved.parent)
    if parents is None:
        return data
    if isinstance(parents, str):
        parents = [parents]
    if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
        raise ConfigError(f"{path}: extends: must be a file name or a list of file names")
    merged: dict[str, Any] = {}
    for parent in parents:
        merged = deep_merge(merged, load_file(path.parent / parent, (*_chain, resolved)))
    return deep_merge(merged, data)


def _is_secret(annotation: Any) -> bool:
    return annotation is SecretStr or any(_is_secret(a) for a in get_args(annotation))


def _is_path(annotation: Any) -> bool:
    """Whether a field's type is a path (``Path``, ``FilePath``, ``Path | None`` …)."""
    if annotation is Path or (isinstance(annotation, type) and issubclass(annotation, Path)):
        return True
    return any(_is_path(a) for a in get_args(annotation))


def absolute_paths(section: str, raw: dict[str, Any], model: type[BaseModel],
                   origins: dict[str, str]) -> dict[str, Any]:
    """``raw`` with its relative path fields made absolute, against the folder of the file that stated each one
    (the working directory for ``--set``, the command line and the embedded default), before validation, so
    ``FilePath`` checks look in the right place and the session's saved setup records where files really are."""
    out = dict(raw)
    for name, info in model.model_fields.items():
        value = out.get(name)
        if isinstance(value, str) and value and _is_path(info.annotation):
            path = Path(value).expanduser()
            if not path.is_absolute():
                out[name] = str((Path(origins.get(f"{section}.{name}", ".")) / path).resolve())
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``a.b=value`` with the value read as YAML (so 30 is a number and [1, 2] a list)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip() or any(not part for part in key.strip().split(".")):
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE with a dotted key, e.g. robot.control_hz=30")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key.strip().split("."), value


def apply_overrides(data: dict[str, Any], overrides: list[tuple[list[str], Any]]) -> dict[str, Any]:
    """Apply parsed overrides; ``type`` changes go first so a new component does not inherit old keys."""
    ordered = sorted(overrides, key=lambda kv: 0 if kv[0][-1] == "type" and len(kv[0]) == 2 else 1)
    out = copy.deepcopy(data)
    for path, value in ordered:
        node = out
        for i, part in enumerate(path[:-1]):
            child = node.get(part)
            if child is None:
                child = node[part] = {}
            elif isinstance(child, str) and tuple(path[: i + 1]) == NAMED_ALONE:
                child = node[part] = {"type": child}
            if not isinstance(child, dict):
                raise ConfigError(f"--set {'.'.join(path)}: {'.'.join(path[: i + 1])} is not a section")
            node = child
        last = path[-1]
        if last == "type" and len(path) == 2 and isinstance(node.get("type"), str) and node["type"] != value:
            node.clear()
        node[last] = value
        out.get(ORIGINS, {}).pop(".".join(path), None)  # relative to the working directory, not a file
    return out


def _pydantic_problems(prefix: str, exc: ValidationError, model: type[BaseModel] | None = None) -> list[str]:
    problems = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in (prefix, *err["loc"]) if p != "")
        msg = err["msg"]
        if err["type"] == "extra_forbidden":
            msg = "unknown key" + (f"; known: {', '.join(sorted(model.model_fields))}"
                                   if model is not None and len(err["loc"]) == 1 else "")
        elif err["type"] == "value_error":  # a validator's own sentence, without pydantic's "Value error, "
            msg = str(err.get("ctx", {}).get("error", msg))
        elif err["type"] == "missing" and model is not None and len(err["loc"]) == 1 and \
                (field := model.model_fields.get(str(err["loc"][0]))) is not None and field.description:
            msg += f": {field.description}"  # what to give ("input.path: Field required" named no trace file)
        if err["type"] != "extra_forbidden" and "input" in err and not isinstance(err["input"], dict | list):
            msg += f" (got {err['input']!r})"
        problems.append(f"{loc}: {msg}")
    return problems


def build_section(registry: Registry, section: str, kind: str, raw: Any) -> Section:
    """Validate one component section (``{type: ..., **config}``); raises ConfigError."""
    problems: list[str] = []
    result = _validate_component(registry, section, kind, raw, problems)
    if result is None:
        raise ConfigError(problems)
    return result


def _validate_component(registry: Registry, section: str, kind: str, raw: Any,
                        problems: list[str], origins: dict[str, str] | None = None,
                        resolved: dict[str, Any] | None = None) -> Section | None:
    if not isinstance(raw, dict):
        problems.append(f"{section}: must be a mapping with a 'type', got {raw!r}")
        return None
    raw = dict(raw)
    name = raw.pop("type", None)
    if name is None:
        flag = f", or --{section} NAME" if section in ("robot", "input", "controller", "ui") else ""
        problems.append(f"{section}.type: missing; available: {', '.join(registry.names(kind)) or 'none'} (its "
                        f"settings need it chosen: --set {section}.type=NAME{flag})")
        return None
    try:
        component = registry.get(kind, str(name), where=f"{section}.type")
    except ConfigError as exc:
        problems.extend(exc.problems)
        return None
    known = set(component.config.model_fields) | {
        f.alias for f in component.config.model_fields.values() if f.alias}
    unknown = sorted(set(raw) - known)
    for key in unknown:
        problems.append(f"{section}.{key}: unknown key for {SINGULAR[component.kind]} {name!r}; "
                        f"known: {', '.join(sorted(known)) or 'none'}")
    if unknown:
        return None
    raw = absolute_paths(section, raw, component.config, origins or {})
    if resolved is not None:
        resolved.update(raw)
    try:
        return Section(component, component.config.model_validate(raw))
    except ValidationError as exc:
        problems.extend(_pydantic_problems(section, exc, component.config))
        return None


def _validate_plain(model: type[BaseModel], section: str, raw: Any, problems: list[str]) -> Any:
    try:
        return model.model_validate(raw or {})
    except ValidationError as exc:
        problems.extend(_pydantic_problems(section, exc, model))
        return None


def only_grounding(registry: Registry) -> str | None:
    """The grounding a setup that names none gets: the one installed (found as a third party's would be; with
    several, the setup's ``grounding.type`` chooses), or None."""
    names = registry.names("groundings")
    return names[0] if len(names) == 1 else None


def default_grounding(registry: Registry, controller: Section, problems: list[str]) -> Section | None:
    """A controller that needs language gets the grounding installed by default (with several: none, and the
    problem says to choose one)."""
    if not controller.component.declared(Controller, "needs_language"):
        return None
    name = only_grounding(registry)
    if name is None:
        names = registry.names("groundings")
        choose = f"choose one of {', '.join(names)} with grounding.type" if names else "none is installed"
        problems.append(f"grounding: controller {controller.component.name!r} needs a grounding; {choose}")
        return None
    return _validate_component(registry, "grounding", "groundings", {"type": name}, problems)


def _named(registry: Registry, kind: str, section: object) -> Component | None:
    """The component a raw setup section names by its ``type`` (None: no such section, or no such name)."""
    name = section.get("type") if isinstance(section, dict) else None
    return registry.find(kind, name) if isinstance(name, str) else None


def _display_for_input(registry: Registry, data: dict[str, Any], problems: list[str]) -> None:
    """A device whose frames come from a display (the web page's pad: its factory's ``needs_display``) brings
    that display: ``ui.type`` is filled in when the setup leaves it out, and another type is an error."""
    component = _named(registry, "inputs", data.get("input"))
    needed = _needs_display(component)
    if component is None or needed is None:
        return
    ui = data.get("ui")
    if ui is None:
        data["ui"] = {"type": needed}
    elif isinstance(ui, dict) and "type" not in ui:
        ui["type"] = needed
    elif isinstance(ui, dict) and ui["type"] != needed:
        problems.append(f"ui.type: input {component.name!r} needs ui.type {needed!r}, got {ui['type']!r}")


def _needs_display(component: Component | None) -> str | None:
    """The display an input's frames come from (``InputDevice.needs_display``), or None."""
    return component.declared(InputDevice, "needs_display") if component is not None else None


def grounding_for(registry: Registry, controller: Section, where: str) -> Grounding:
    """The grounding a setup would give this controller, built, with its model's own exemplars (a tool's, which
    has no setup); a ConfigError when the controller reads no instruction or no single grounding is installed."""
    problems: list[str] = []
    section = default_grounding(registry, controller, problems)
    if section is None:
        raise ConfigError(problems or [f"{where}: no grounding for controller {controller.component.name!r} (it "
                                       "reads no instruction)"])
    share_model_folder(section, controller)
    return section.build()


def share_model_folder(grounding: Section, controller: Section) -> None:
    """``grounding.bank`` defaults to ``controller.model``: the exemplars the model was trained on."""
    config: Any = grounding.config  # a grounding's config with a bank field (checked first)
    if "bank" in type(config).model_fields and config.bank is None:
        theirs: Any = controller.config
        model = theirs.model if "model" in type(theirs).model_fields else None
        if model is not None:
            config.bank = model


def with_preset(data: dict[str, Any], registry: Registry) -> dict[str, Any]:
    """The setup on top of its robot's preset (docs/setups.md, "Robot presets").

    A preset is a partial setup the robot plugin registers, plus ``models``: a model folder per controller type,
    filled in when the controller section names none. The setup's own fields win; a section that names another
    ``type`` replaces the preset's whole (``--controller endeff`` drops the preset's LILA model).
    """
    component = _named(registry, "robots", data.get("robot"))
    preset = component.extras.get("preset") if component is not None else None
    if component is None or not preset:
        return data
    base = copy.deepcopy({k: v for k, v in preset.items() if k != "models"})
    base["robot"] = {**base.get("robot", {}), "type": component.name}
    merged = deep_merge(base, data)
    controller = merged.get("controller")
    models = preset.get("models", {})
    if isinstance(controller, dict) and "model" not in controller and controller.get("type") in models:
        controller["model"] = str(models[controller["type"]])
    return merged


def _unknown_robots_presets(data: dict[str, Any], registry: Registry) -> set[str]:
    """With an unknown robot type, the sections some known robot's preset would supply: their absence is a
    knock-on of the misspelled robot (already said), not a problem of its own. Sections no preset supplies (the
    input) are still reported."""
    robot = data.get("robot")
    if not (isinstance(robot, dict) and isinstance(robot.get("type"), str)) or \
            registry.find("robots", robot["type"]) is not None:
        return set()
    supplied: set[str] = set()
    for name in registry.names("robots"):
        component = registry.find("robots", name)
        supplied.update((component.extras.get("preset") or {}) if component is not None else {})
    return supplied - {"robot", "models"}


def build(data: dict[str, Any], registry: Registry) -> Setup:
    """Validate a merged setup against the installed components; raises ConfigError with every problem."""
    problems: list[str] = []
    origins = data.get(ORIGINS, {})
    data = with_preset({k: copy.deepcopy(v) for k, v in data.items() if k != ORIGINS}, registry)
    for key in data:
        if key not in TOP_LEVEL:
            hint = " (a session's scene is its robot's: robot.scene, --set robot.scene.KEY=VALUE)" \
                if key == "scene" else ""
            problems.append(f"{key}: unknown section; expected one of {', '.join(TOP_LEVEL[1:])}{hint}")
    ui_off = isinstance(data.get("ui"), dict) and data["ui"].get("type") == NO_DISPLAY
    if ui_off:
        if set(data["ui"]) - {"type"}:
            problems.append(f"ui: type {NO_DISPLAY!r} takes no other fields")
        component = _named(registry, "inputs", data.get("input"))
        needed = _needs_display(component)
        if component is not None and needed:
            problems.append(f"ui.type: input {component.name!r} is a display's own input; it needs ui.type "
                            f"{needed!r}, not {NO_DISPLAY!r}")
    else:
        _display_for_input(registry, data, problems)
    sections: dict[str, Section | None] = {}
    scene: Section | None = None
    presets = _unknown_robots_presets(data, registry)
    for section, kind in SECTIONS.items():
        raw = None if section == "ui" and ui_off else data.get(section)  # kept as given, for setup.yaml
        if raw is None and (section in OPTIONAL or section in presets):
            sections[section] = None
            continue
        if raw is None:
            problems.append(f"{section}: missing; available: {', '.join(registry.names(kind)) or 'none'} "
                            f"(--set {section}.type=NAME, or --{section} NAME)")
            sections[section] = None
            continue
        if section == "robot" and isinstance(raw, dict) and "scene" in raw:
            raw = dict(raw)
            scene_raw = raw.pop("scene")
            if scene_raw is not None:
                scene_raw = {"type": scene_raw} if isinstance(scene_raw, str) else scene_raw
                scene = _validate_component(registry, "robot.scene", "scenes", scene_raw, problems)
        resolved: dict[str, Any] = {}
        sections[section] = _validate_component(registry, section, kind, raw, problems, origins, resolved)
        if isinstance(data.get(section), dict):
            data[section].update({k: v for k, v in resolved.items() if k in data[section]})
    if sections["grounding"] is None and sections["controller"] is not None:
        sections["grounding"] = default_grounding(registry, sections["controller"], problems)
    if sections["grounding"] is not None and sections["controller"] is not None:
        share_model_folder(sections["grounding"], sections["controller"])
    safety = _validate_plain(SafetyConfig, "safety", data.get("safety"), problems)
    if isinstance(data.get("log"), dict):
        data["log"] = absolute_paths("log", data["log"], LogConfig, origins)
    log = _validate_plain(LogConfig, "log", data.get("log"), problems)
    session = _validate_plain(SessionConfig, "session", data.get("session"), problems)
    if problems:
        raise ConfigError(problems)
    return Setup(robot=sections["robot"], scene=scene, input=sections["input"],  # type: ignore[arg-type]
                 controller=sections["controller"], grounding=sections["grounding"],  # type: ignore[arg-type]
                 safety=safety, log=log, session=session, data=data, ui=sections["ui"], ui_off=ui_off)


def build_component(kind: str, raw: dict[str, Any], where: str) -> Any:
    """Build a registered component from its section (``{type: NAME, **config}``), validated like a setup's.

    For components that compose others through the registry instead of importing them; ``where`` names the
    field in error messages (``input.source``).
    """
    from .plugins import registry

    return build_section(registry(), where, kind, raw).build()
