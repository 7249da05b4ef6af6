"""Building components by name for the tools (demos, studies, benchmarks), with the same validation as setups."""
from __future__ import annotations

from typing import Any, cast

from .errors import ConfigError
from .plugins import Registry
from .robot import RobotBackend, RobotConfig
from .scene import Scene
from .setups import build_section, parse_override


def robot_and_scene(registry: Registry, scene_name: str | None, robot_name: str | None,
                    robot_config: dict[str, Any] | None = None,
                    scene_config: dict[str, Any] | None = None) -> tuple[RobotBackend, Scene | None, float]:
    """(robot, attached scene or None, control_hz); the robot defaults to the scene's ``default_robot``."""
    scene_section = None
    if scene_name:
        scene_section = build_section(registry, "scene", "scenes", {"type": scene_name, **(scene_config or {})})
    if robot_name is None:
        robot_name = scene_section.component.declared(Scene, "default_robot") if scene_section else None
    if robot_name is None:
        raise ConfigError("--robot: required (the scene names no default robot)")
    robot_section = build_section(registry, "robot", "robots",
                                  {"type": robot_name, "headless": True, **(robot_config or {})})
    robot = robot_section.build()
    if not robot.can_teleport:  # the tools run in simulated time, many worlds at once
        robot.close()
        raise ConfigError(f"--robot: {robot_name!r} is a real arm; this tool runs simulated worlds in simulated "
                          "time (use a simulator, e.g. panda-bullet)")
    scene = None
    if scene_section is not None:
        try:
            scene = scene_section.build()
            scene.setup(robot)
        except Exception:
            robot.close()
            raise
    return robot, scene, cast(RobotConfig, robot_section.config).control_hz


def world_settings(pairs: list[str]) -> dict[str, dict[str, Any]]:
    """A tool's ``--set robot.KEY=VALUE`` / ``scene.KEY=VALUE``: the robot's and the scene's config for every world
    it builds (validated when the first one is built)."""
    out: dict[str, dict[str, Any]] = {"robot": {}, "scene": {}}
    for text in pairs:
        path, value = parse_override(text)
        if path[0] not in out or len(path) != 2 or path[1] == "type":
            raise ConfigError(f"--set {text!r}: only robot.KEY=VALUE or scene.KEY=VALUE (a field of the robot's or "
                              "the scene's config)")
        out[path[0]][path[1]] = value
    return out
