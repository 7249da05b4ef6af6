"""``LilaEnv``: a session as a gymnasium environment, on the robot, scene, controller and safety filter that
``lila-run`` builds from the same setup (robot presets, bundled models and the grounding included).

Each episode is one session in simulated time, stepped by the agent (``ControlLoop.begin``/``advance``); every
action goes through the control's input, the controller and the safety filter, exactly as a person's stick.

- **action**: ``Box(-1, 1)`` of the control's input axes (2 for ``lila``, ``nolang`` and ``endeff``; one per
  joint for ``joints``, each a fraction of that joint's datasheet speed), then ``gripper`` (> 0: closed), then,
  for a control with modes (``endeff``), ``mode`` (> 0 steps to the next mode; once per rise above 0).
- **observation**: ``Dict`` of ``q``, ``dq`` (rad, rad/s), ``tool`` (position and quaternion xyzw of the tool),
  ``gripper`` (opening width in m, and 1 when closed), ``objects`` (one row of position and quaternion per
  object in :attr:`LilaEnv.object_names`) and, with ``image=True``, ``image`` (the camera, uint8).
- **reward**: 1 for each of the task's subtasks the scene scores for the first time in the episode (reach,
  grasp, bring, complete on the breakfast scene: at most 4 an episode), else 0.
- **terminated** when the scene scores the task complete; **truncated** at ``max_seconds`` of session time.
- **reset(seed=..., options={"task": ..., "instruction": ...})**: a seed lays the same table out again.
"""
from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lila_core import ConfigError, RobotState, setups
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.plugins import PluginManager
from lila_core.robot import RobotConfig

from .device import ActionInput

#: how far past its limits a joint's observation may read (the filter stops it 0.1 rad short; physics may push)
SLACK = 0.3
#: positions are observed within this many metres of the world's origin (an object fallen off the table is
#: observed at that bound, not below it)
REACH = 5.0
#: ``control`` names that are not a controller's own: raw joint velocities through the ``direct`` controller
ALIASES = {"joints": ("direct", {"gain": 1.0})}


class LilaEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # the default control rate; see control_hz

    def __init__(self, robot: str = "panda-bullet", scene: str | None = None, task: str | None = None,
                 control: str = "lila", instruction: str | None = None, max_seconds: float = 60.0,
                 image: bool = False, image_scale: float = 0.25, setup: dict | None = None,
                 render_mode: str | None = None):
        controller, controller_config = ALIASES.get(control, (control, {}))
        data: dict[str, Any] = {"robot": {"type": robot, "headless": True}, "input": {"type": "gym"},
                                "controller": {"type": controller, **controller_config}}
        if scene is not None:
            data["robot"]["scene"] = scene
        data = setups.deep_merge(data, setup or {})
        self.setup = setups.build(data, PluginManager().registry)
        if self.setup.scene is None:
            raise ConfigError(f"robot {robot!r}: no scene (give scene=...); an episode is a scene's task")
        self.robot = self.setup.robot.build()
        try:
            if not getattr(self.robot, "can_teleport", True):
                raise ConfigError(f"robot {robot!r} is a real arm: an environment steps a simulator, in "
                                  "simulated time")
            self.scene = self.setup.scene.build()
            self.scene.setup(self.robot)
            self.tasks = list(self.scene.tasks)
            self.task = task or self.tasks[0]
            if self.task not in self.tasks:
                raise ConfigError(f"task: unknown task {self.task!r}; available: {', '.join(self.tasks)}")
            self.controller = self.setup.controller.build()
            self.grounding = self.setup.grounding.build() if self.setup.grounding is not None else None
        except Exception:
            self.robot.close()
            raise
        self.device = ActionInput(fed=True)
        self.instruction = instruction
        self.control_hz = float(cast(RobotConfig, self.setup.robot.config).control_hz)
        self.max_steps = int(round(max_seconds * self.control_hz))
        self.image, self.image_scale, self.render_mode = image, image_scale, render_mode
        self.loop: ControlLoop | None = None
        self.state: RobotState | None = None
        self._mode_high = False
        self._layout(None)  # the table once, to size the observation
        self.object_names = sorted(n for n in self.scene.visible() if not n.startswith("marble-"))
        self.controller.setup(self.robot)
        self.axes = int(getattr(self.controller, "input_axes", None) or 2)
        self.modes = getattr(self.controller, "mode", None) is not None
        self.action_space: spaces.Box = spaces.Box(-1.0, 1.0, (self.axes + 1 + self.modes,), np.float32)
        limits = self.robot.limits()
        q_lo, q_hi = np.asarray(limits.q_min) - SLACK, np.asarray(limits.q_max) + SLACK
        dq_hi = 2.0 * np.asarray(limits.dq_max)
        pose = np.array([REACH] * 3 + [1.0] * 4, dtype=np.float32)
        obs: dict[str, spaces.Space[Any]] = {
            "q": spaces.Box(q_lo.astype(np.float32), q_hi.astype(np.float32), dtype=np.float32),
            "dq": spaces.Box((-dq_hi).astype(np.float32), dq_hi.astype(np.float32), dtype=np.float32),
            "tool": spaces.Box(-pose, pose, dtype=np.float32),
            "gripper": spaces.Box(0.0, np.array([0.2, 1.0], dtype=np.float32), dtype=np.float32),
            "objects": spaces.Box(-np.tile(pose, (len(self.object_names), 1)),
                                  np.tile(pose, (len(self.object_names), 1)), dtype=np.float32)}
        if image:
            frame = self.robot.render(scale=image_scale)
            obs["image"] = spaces.Box(0, 255, frame.shape, np.uint8)
        self.observation_space: spaces.Dict = spaces.Dict(obs)

    def _layout(self, seed: int | None) -> None:
        self.robot.reset(seed)
        self.scene.reset(seed)

    # -- gymnasium ---------------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):  # type: ignore[override]
        super().reset(seed=seed)
        options = options or {}
        self.end_episode()
        task = options.get("task", self.task)
        if task not in self.tasks:
            raise ConfigError(f"options.task: unknown task {task!r}; available: {', '.join(self.tasks)}")
        instruction = options.get("instruction", self.instruction)
        if instruction is None and self.grounding is not None:
            instruction = self.scene.requests(task)[0]  # the task in a person's words
        layout = int(self.np_random.integers(2**31 - 1))  # from the episode's seed: the same seed, the same table
        # the episode's task stays the one asked for, whatever the words are understood as: reward and
        # termination follow it
        loop_options = LoopOptions(control_hz=self.control_hz, fast=True, seed=layout, task=task, fixed_task=True,
                                   instruction=instruction, stop_on_complete=False, safety=self.setup.safety)
        loop = ControlLoop(self.robot, self.device, self.controller, loop_options, scene=self.scene,
                           grounding=self.grounding)
        self.device.set((0.0,) * self.axes)
        self.state = loop.begin()
        self.loop = loop  # only a session that began is one to finish
        self._mode_high = False
        self._achieved: dict[str, bool] = {}
        return self._observe(), self._info()

    def step(self, action):  # type: ignore[no-untyped-def]
        if self.loop is None:
            raise RuntimeError("step() before reset()")
        a = np.clip(np.nan_to_num(np.asarray(action, dtype=np.float64).ravel(), nan=0.0), -1.0, 1.0)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action of shape {a.shape}; expected {self.action_space.shape}")
        events = set()
        if (a[self.axes] > 0) != self.loop.gripper_closed:
            events.add("gripper")
        if self.modes:
            high = bool(a[self.axes + 1] > 0)
            if high and not self._mode_high:
                events.add("mode")
            self._mode_high = high
        self.device.set(tuple(float(x) for x in a[:self.axes]), frozenset(events))
        self.state = self.loop.advance()
        achieved = {k: v for k, v in self.loop.achieved.items() if v}
        reward = float(len(set(achieved) - set(self._achieved)))
        self._achieved = achieved
        terminated = bool(achieved.get("complete"))
        truncated = not terminated and self.loop.steps >= self.max_steps
        return self._observe(), reward, terminated, truncated, self._info()

    def render(self):  # type: ignore[no-untyped-def]
        if self.render_mode == "rgb_array":
            return self.robot.render(scale=self.image_scale)
        return None

    def close(self) -> None:
        self.end_episode()
        self.robot.close()

    # -- what the agent sees -------------------------------------------------------------------------------------
    def _observe(self) -> dict:
        st, seen = self.state, self.scene.visible()
        assert st is not None and self.loop is not None  # reset() began a session
        objects = np.array([[*seen[n].position, *seen[n].orientation] if n in seen else [0.0] * 7
                            for n in self.object_names], dtype=np.float32).reshape(len(self.object_names), 7)
        obs = {"q": np.asarray(st.q, dtype=np.float32), "dq": np.asarray(st.dq, dtype=np.float32),
               "tool": np.asarray(st.ee_pose, dtype=np.float32),
               "gripper": np.array([st.gripper, float(self.loop.gripper_closed)], dtype=np.float32),
               "objects": objects}
        boxes = {k: cast(spaces.Box, self.observation_space[k]) for k in obs}  # each made a Box in __init__
        obs = {k: np.clip(v, boxes[k].low, boxes[k].high) for k, v in obs.items()}
        if self.image:
            obs["image"] = self.robot.render(scale=self.image_scale)
        return obs

    def _info(self) -> dict:
        loop = self.loop
        assert loop is not None  # reset() began a session
        g = loop.grounded
        record = loop.last_record or {}
        return {"task": loop.task, "subtasks": dict(loop.achieved), "safety": list(record.get("safety", [])),
                "instruction": loop.instruction, "understood": g.exemplar if g is not None and g.accepted else None,
                "t": loop.steps / self.control_hz}

    def end_episode(self) -> None:
        """Finish the running episode's session (its ramp to rest, its summary), if one is running."""
        if self.loop is not None:
            self.loop.finish("ended")
            self.loop = None
