"""Assemble a validated setup into running components and run one session."""
from __future__ import annotations

import logging
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, cast

import yaml

from .controller import Controller
from .display import NO_MODES, Display, DisplayHub, TerminalPrompt
from .errors import ConfigError, LilaError
from .grounding import Grounding
from .inputs import InputDevice
from .loop import ControlLoop, LoopOptions
from .pictures import PictureRecorder
from .plugins import Component, Registry, registry
from .robot import RobotBackend, RobotConfig
from .scene import Scene
from .session import SessionLog, jsonable, read_steps, session_dir
from .setups import Section, Setup

log = logging.getLogger("lila.run")
#: the bound of a simulated person's session that names none (the embedded default session's minute)
PERSON_SESSION_S = 60.0


def _build(section: Section, what: str) -> Any:
    try:
        return section.build()
    except (ConfigError, LilaError):
        raise
    except Exception as exc:
        raise LilaError(f"cannot start {what} {section.component.name!r}: {type(exc).__name__}: {exc}") from exc


def _at_keyboard(fast: bool) -> bool:
    """A person at the keyboard (stdin) of a real-time session, whether or not the terminal's output is also
    logged (``2>&1 | tee``)."""
    return not fast and sys.stdin is not None and sys.stdin.isatty()


def _at_terminal(fast: bool) -> bool:
    return _at_keyboard(fast) and sys.stderr.isatty()


def _controls(device: InputDevice, controller: Controller) -> list[str]:
    """The device's banner, and a word where the controller makes one of its keys do nothing."""
    try:
        lines = list(device.controls())
    except Exception:  # a banner is a courtesy
        return []
    if lines and controller.mode is None:
        lines.append(f"({NO_MODES})")
    return lines


def ask_instruction(grounding: Grounding) -> str | None:
    """Ask on the terminal (on stderr: stdout is the command's) until an instruction is accepted (empty: none)."""
    while True:
        print("What should the arm do? (e.g. 'put the banana in the basket') > ", end="", file=sys.stderr,
              flush=True)
        try:
            text = input().strip()
        except EOFError:
            return None
        if not text:
            return None
        if grounding is None:
            return text
        result = grounding.understand(text)
        if result.accepted:  # the loop grounds it again at the start (embedding cached) and says what it understood
            return text
        if result.reason:  # a question, a negation, or STOP (nothing moves yet)
            print(f"  {result.reason}", file=sys.stderr)
            continue
        options = "; ".join(f"{e!r}" for e, _, _ in result.alternatives[:3])
        print(f"  not understood (closest: {options}); please rephrase", file=sys.stderr)


def _no_window(robot: RobotBackend, setup: Setup) -> bool:
    """A person's real-time session at a terminal, on a robot that can show a camera view but has no window
    of its own (a simulator run headless, or on a machine with no display)."""
    camera = robot.render is not None and not robot.gui
    return _at_keyboard(setup.session.fast) and camera


def _displays(setup: Setup, robot: RobotBackend, device: InputDevice) -> dict[str, Display]:
    """The setup's display; without one, a person's real-time session is shown in the terminal (when the
    ``terminal`` display is installed and logging is not quieted), and a person who would not see the arm is
    sent to a view of it: a device that declares ``default_display`` (the keyboard: the page) brings it unless
    ``ui.type: none``, and otherwise one line says that ``--ui web`` shows the arm. A person at the terminal keeps
    its status line beside a display the setup chose (a newcomer with ``--ui web`` lost the gripper's messages)."""
    found = registry()
    terminal = _declaring(found, "status_line")
    at_terminal = not setup.session.fast and log.isEnabledFor(logging.INFO) and terminal is not None
    if setup.ui is not None:
        chosen = {setup.ui.component.name: _build(setup.ui, "display")}
        if at_terminal and terminal is not None and terminal.name not in chosen and _at_keyboard(setup.session.fast):
            chosen[terminal.name] = terminal.build(terminal.config())
        return chosen
    if not at_terminal or terminal is None:
        return {}
    shown: dict[str, Display] = {terminal.name: terminal.build(terminal.config())}
    if _no_window(robot, setup):
        wanted = device.default_display
        view = found.find("displays", wanted) if wanted and not setup.ui_off else None
        if view is not None:  # on a free port: nobody asked for it, so it never stops the session over one
            config = view.config()
            if "port" in type(config).model_fields:
                config = config.model_copy(update={"port": 0})
            shown[view.name] = view.build(config)
            log.info("no window shows the arm here: the operator's page does (the link below; --ui none "
                     "turns it off, --ui web --set ui.port=N serves it on a port of your choice)")
        elif (camera := _declaring(found, "shows_arm")) is not None:
            log.info("no window shows the arm here: add --ui %s to see it (pictures of the session go to its "
                     "folder)", camera.name)
    return shown


def _declaring(found: Registry, role: str) -> Component | None:
    """The first installed display (by name) that declares ``role`` (``Display.status_line``, ``shows_arm``),
    found as a third party's would be."""
    return next((c for n in found.names("displays")
                 if (c := found.find("displays", n)) is not None and c.declared(Display, role)), None)


def _warm_up(grounding: Grounding, hub: DisplayHub | None) -> None:
    """Load the grounding's model before the loop starts, so the first instruction typed on a display is answered
    in milliseconds; loading it during the session (seconds of a busy interpreter) would make the loop miss
    its periods."""
    message = "loading the language model; the session starts in a few seconds"
    log.info(message)
    if hub is not None:
        hub.notify(message)
    try:
        grounding.ground("hello")
    except Exception as exc:  # the session's own grounding reports failures per instruction
        log.warning("the grounding failed to load: %s", exc)
        return
    log.info("the language model is ready")
    if hub is not None:
        hub.notify("the language model is ready: say what the arm should do")


def _practise(setup: Setup, robot: RobotBackend, device: InputDevice, grounding: Grounding | None) -> None:
    """A simulated person practises the method on the same scene first, in headless worlds of its own built from
    the setup, under its safety settings (simulated time, before the session's first step). Never beside a
    robot that cannot be reset: a real arm is never practised on, nor a second connection opened to it."""
    scene_section = setup.scene
    if not device.practice_s or scene_section is None:
        return
    if not robot.can_teleport:
        log.warning("the simulated person does not practise beside a robot that cannot be reset (a real arm)")
        return
    from .practice import World

    config = setup.robot.config
    headless = config.model_copy(update={"headless": True}) if "headless" in type(config).model_fields else config

    def world() -> World:
        robot = _build(replace(setup.robot, config=headless), "robot")
        scene = _build(scene_section, "scene")
        scene.setup(robot)
        return World(robot, scene, _build(setup.controller, "controller"))

    started = time.perf_counter()
    log.info("the simulated person practises with the method first (%.0f s of simulated time, in a world of its "
             "own)", device.practice_s)
    task = setup.session.task  # a session that names its task is practised on it; otherwise on every task
    done = device.practise(world, grounding, setup.session.seed or 0, setup.safety, [task] if task else None)
    log.info("the simulated person practised for %.0f s of simulated time (%.1f s)", done.used_s,
             time.perf_counter() - started)


def _person_has_a_task(setup: Setup, device: InputDevice, grounding: Grounding | None, scene: Scene) -> None:
    """A simulated person whose session names no task learns it from an instruction (its own request, or
    ``--instruction``) grounded to one; without either it would wait for ever, so the setup is refused."""
    tasks = ", ".join(scene.tasks)
    if grounding is None:
        given = " (nor --instruction's)" if setup.session.instruction else ""
        raise ConfigError(f"session.task: controller {setup.controller.component.name!r} reads no instruction{given}, "
                          f"so the simulated person ({setup.input.component.name!r}) has no task: say it with --set "
                          f"session.task=NAME ({tasks})")
    if not (device.types_instructions or setup.session.instruction):
        raise ConfigError(f"session.task: the simulated person ({setup.input.component.name!r}) has no request to "
                          f"make: give one with --instruction TEXT, or the task with --set session.task=NAME ({tasks})")


def _marks(scene: Scene | None, task: str | None) -> dict[str, Any]:
    """The objects where the session left them, and the task's object and target, for trajectory.png."""
    if scene is None:
        return {}
    try:
        objects = {name: tuple(seen.position) for name, seen in scene.visible().items()}
        sheet = scene.sheet(task) if task else None
    except Exception as exc:  # a picture is a courtesy
        log.warning("trajectory.png without its objects: %s", exc)
        return {}
    if sheet is not None and sheet.contents:  # the marbles are many and small: the cup shows where they are
        objects = {n: p for n, p in objects.items() if not n.startswith(sheet.contents)}
    return {"objects": objects, "target": sheet.target if sheet else None, "held": sheet.object if sheet else None}


def run_session(setup: Setup) -> tuple[dict[str, Any], Path]:
    """Build robot, scene, input, controller and grounding, run the loop, and return (summary, session folder)."""
    robot = _build(setup.robot, "robot")
    try:
        if setup.session.fast and not robot.can_teleport:
            raise ConfigError(f"session.fast: simulated time needs a simulator; {setup.robot.component.name!r} "
                              "is a real arm and runs in real time (drop --fast)")
        scene = _build(setup.scene, "scene") if setup.scene else None
        if scene is not None and setup.scene is not None:
            scene.setup(robot)
            task = setup.session.task
            if task is not None and task not in scene.tasks:
                raise ConfigError(f"session.task: unknown task {task!r} for scene {setup.scene.component.name!r};"
                                  f" available: {', '.join(scene.tasks)}")
        device = _build(setup.input, "input")
        controller = _build(setup.controller, "controller")
        grounding = _build(setup.grounding, "grounding") if setup.grounding else None
        if device.plays_person and scene is not None and setup.session.task is None:
            _person_has_a_task(setup, device, grounding, scene)
        _practise(setup, robot, device, grounding)
        displays = _displays(setup, robot, device)
        at_page = any(d.takes_instructions for d in displays.values())  # the person types them on a display
        person = device.types_instructions  # a simulated person types its own
        s = setup.session
        if device.plays_person and s.steps is None and s.duration_s is None:
            # nobody is at the terminal to end a simulated person's session: it ends as the default one does
            keep = "stop_on_complete" in s.model_fields_set  # a choice given is kept; the bound is added
            s = s.model_copy(update={"duration_s": PERSON_SESSION_S,
                                     "stop_on_complete": s.stop_on_complete if keep else True})
            log.warning("session: a simulated person's session without --duration or --steps ends %safter %g s",
                        "when the task is complete, or " if s.stop_on_complete else "", PERSON_SESSION_S)
        console = s.console
        if console is None:  # a person at a terminal, with a device that does not read the terminal itself
            at_terminal = _at_keyboard(s.fast) and not device.reads_terminal
            # a real arm's reset may be typed there ("reset"), whoever takes the instructions
            real_arm = not robot.can_teleport
            console = at_terminal and ((grounding is not None and not at_page and not person) or real_arm)
        options = LoopOptions(control_hz=cast(RobotConfig, setup.robot.config).control_hz, fast=s.fast, steps=s.steps,
                              duration_s=s.duration_s, seed=s.seed, task=s.task, instruction=s.instruction,
                              stop_on_complete=s.stop_on_complete, console=console, safety=setup.safety,
                              on_sigterm=True)
        loop = ControlLoop(robot, device, controller, options, scene=scene, grounding=grounding)
        hub = DisplayHub(loop, displays, _controls(device, controller)) if displays else None
        summary: dict[str, Any] | None = None
        pictures: PictureRecorder | None = None
        try:
            # a missing device is said before anything is asked or written: a device of its own is opened now
            # (the terminal, which the instruction prompt needs as it is, only checked: opened and closed)
            if not device.needs_session and device.needs_display is None:  # a display's device: once it started
                loop.open_device()
                if device.reads_terminal:
                    loop.close_device()  # the loop opens it again at the start
            if hub is not None:
                hub.open()  # a page that cannot serve stops the session here, before anything moves
            if device.needs_display is not None and (source := displays.get(device.needs_display)) is not None:
                device.from_display(source.for_device())  # the page's pad gets the page it reads
            if device.reads_terminal:  # the keyboard shares the terminal's line with the status line
                for shown in displays.values():
                    if shown.status_line and isinstance(prompt := shown.for_device(), TerminalPrompt):
                        device.from_display(prompt)
            if controller.needs_language and not s.instruction and not person and not at_page:
                if _at_terminal(s.fast) and grounding is not None:
                    options.instruction = ask_instruction(grounding)
                elif device.reads_terminal:  # it takes instructions itself (its banner says how)
                    log.info("no instruction yet: type one with the device's instruction key; the arm stays still "
                             "until then")
                elif not console:
                    log.warning("controller %r needs an instruction: give --instruction TEXT, or type one with "
                                "--set session.console=true; the arm stays still until then",
                                setup.controller.component.name)
            # the session's folder exists once the session really starts: a device of its own that failed, a
            # page that could not serve or a prompt left with Ctrl-C leave nothing behind (a simulated
            # person's or the page's pad, opened onto the session, fail at its start: summary started false)
            folder = session_dir(setup.log.dir)
            (folder / "setup.yaml").write_text(yaml.safe_dump(jsonable(setup.recorded()), sort_keys=False))
            loop.log = SessionLog(folder)
            log.info("session folder %s", folder)
            if setup.log.pictures and robot.render is not None:
                pictures = PictureRecorder(robot, folder, setup.log.picture_every_s, loop=loop)
                loop.observers.append(pictures)
            if hub is not None:
                loop.observers.append(hub)
            if at_page and grounding is not None and not s.instruction:
                _warm_up(grounding, hub)
            summary = loop.run()
        finally:
            loop.close_device()  # opened here, and the session never ran (run closes it otherwise)
            if hub is not None:
                hub.finish(summary or {"ended_by": "error"})
            if pictures is not None and summary is None:
                pictures.stop()
        if pictures is not None:
            ee = [r["ee"] for r in read_steps(folder) if r.get("ee") is not None]
            if (gif := pictures.finish(summary["duration_s"], ee, _marks(scene, loop.task))) is not None:
                log.info("pictures: start.png, end.png, trajectory.png, %s and %d frames", gif.name,
                         len(pictures.frames))
        return summary, folder
    finally:
        robot.close()
