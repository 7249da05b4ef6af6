"""Displays through the real loop (cross2d, replay input): they see every record and the session's events on
their own thread, can stop the arm through their session, and can neither slow nor crash the loop."""
from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT, read_steps, write_trace
from pydantic import BaseModel

import lila_core
from lila_core import setups
from lila_core.plugins import PluginManager
from lila_core.runner import run_session


class Recorder(lila_core.Display):
    """Keeps what it is given; optionally slow, failing, or pressing STOP at its n-th record."""

    def __init__(self, config):  # type: ignore[no-untyped-def]
        self.config = config
        self.records: list[dict] = []
        self.events: list[tuple[str, dict]] = []
        self.threads: set[str] = set()
        self.session = None
        self.refused: list[str] = []
        Recorder.last = self

    def start(self, session):  # type: ignore[no-untyped-def]
        if self.config.fail_start:
            raise lila_core.LilaError("the recorder cannot start")
        self.session = session

    def step(self, record: dict) -> None:
        self.threads.add(threading.current_thread().name)
        self.records.append(record)
        if self.config.sleep_s:
            time.sleep(self.config.sleep_s)
        if self.config.fail_step:
            raise RuntimeError("a display bug")
        if self.config.send_every:  # a page left open, or a script holding its link, pressing on every step
            self.session.send_event(self.config.send_every)
        if len(self.records) == self.config.stop_at:
            self.session.send_event("stop")
            try:
                self.session.send_event("launch")
            except ValueError as exc:
                self.refused.append(str(exc))

    def event(self, name: str, info: dict) -> None:
        self.events.append((name, info))


class RecorderConfig(BaseModel):
    sleep_s: float = 0.0
    fail_step: bool = False
    fail_start: bool = False
    stop_at: int = 0
    send_every: str = ""


class Plugin:
    @lila_core.hookimpl
    def register_displays(self, register):  # type: ignore[no-untyped-def]
        register("recorder", Recorder, config=RecorderConfig)


def _session(tmp_path, steps: int = 60, fast: bool = True, trace=None, extra=None, **ui):  # type: ignore[no-untyped-def]
    manager = PluginManager()
    manager.add_plugin(Plugin(), "recorder-plugin")
    trace = trace or [{"t": k * 0.05, "axes": [0.5, 0.0]} for k in range(steps)]
    path = write_trace(tmp_path / "push.jsonl", trace)
    data = {"robot": {"type": "cross2d", "scene": "cross"}, "input": {"type": "replay", "path": str(path)},
            "controller": {"type": "direct"}, "ui": {"type": "recorder", **ui},
            "session": {"steps": steps, "fast": fast}, "log": {"dir": str(tmp_path / "session")}, **(extra or {})}
    return run_session(setups.build(data, manager.registry))


def test_a_display_s_enable_never_releases_the_dead_man_switch(tmp_path, caplog):
    """With safety.require_enable, a display that sends 'enable' on every step moves nothing (logged once);
    only the device's own frames carrying 'enable' move the arm."""
    summary, folder = _session(tmp_path, steps=60, fast=False, send_every="enable",  # real time: it keeps up
                               extra={"safety": {"require_enable": True}})
    steps = read_steps(folder)
    assert sum("enable" in s["events"] for s in steps) >= 40  # the display's presses reached the loop
    assert all(not any(s["cmd_safe"]) for s in steps) and max(abs(q) for q in steps[-1]["q"]) == 0.0
    assert summary["safety_events"]["not_enabled"] == 60
    assert caplog.text.count("a display sent 'enable': ignored") == 1

    held = [{"t": k * 0.05, "axes": [0.5, 0.0], "events": ["enable"]} for k in range(60)]
    (tmp_path / "held").mkdir()
    _, folder = _session(tmp_path / "held", steps=60, trace=held, extra={"safety": {"require_enable": True}})
    assert read_steps(folder)[-1]["q"][0] > 0.2  # the device's own dead-man button moves it


@pytest.mark.parametrize("fast", [True, False])
def test_the_task_s_completion_is_said_once_on_the_displays_and_the_terminal(tmp_path, caplog, fast):
    """The session runs on after the task completes (no stop_on_complete): the person is told, once, with what
    they may do next; in simulated time (a demonstration, a study's episode) nobody at it chooses, so no advice."""
    caplog.set_level(logging.INFO, logger="lila")
    up = [{"t": k * 0.05, "axes": [0.0, 1.0]} for k in range(120)]
    summary, _ = _session(tmp_path, steps=120, trace=up, extra={"session": {"steps": 120, "fast": fast, "task": "up"}})
    assert summary["subtasks"]["complete"] and summary["ended_by"] == "steps"
    notices = [info["message"] for name, info in Recorder.last.events if name == "notice"]
    said = [m for m in notices if m.startswith("task complete: up")]
    assert len(said) == 1 and ("reset to try it again" in said[0]) is not fast, said
    assert caplog.text.count("task complete: up") == 1 and ("reset to try it again" in caplog.text) is not fast


def test_a_display_sees_every_step_and_the_session_events_on_its_own_thread(tmp_path):
    summary, folder = _session(tmp_path)
    shown = Recorder.last
    assert [r["t"] for r in shown.records if not r.get("ramp")] == [r["t"] for r in read_steps(folder)
                                                                     if not r.get("ramp")]
    assert shown.events[0][0] == "started" and shown.events[0][1]["tasks"] == ["up", "down", "left", "right"]
    assert shown.events[-1] == ("ended", summary)
    assert shown.threads == {"lila-display-recorder"}
    assert "progress" in shown.records[-1] and shown.records[-1]["q"] == read_steps(folder)[-1]["q"]


def test_a_display_can_stop_the_arm_and_nothing_else(tmp_path):
    _, folder = _session(tmp_path, steps=30, fast=False, stop_at=10)  # real time: the display keeps up
    steps = read_steps(folder)
    stop = next(i for i, s in enumerate(steps) if "stop" in s["events"])
    assert stop >= 10 and all("stop" in s["safety"] for s in steps[stop:])  # logged, and latched
    assert Recorder.last.refused and "unknown event 'launch'" in Recorder.last.refused[0]


def test_a_slow_or_failing_display_neither_slows_nor_stops_the_session(tmp_path, caplog):
    summary, _ = _session(tmp_path, steps=200, sleep_s=0.02)
    assert summary["steps"] == 200 and summary["ended_by"] == "steps"
    assert any(r.get("missed") for r in Recorder.last.records)  # it was given the newest, told what it missed
    assert len(Recorder.last.records) < 200

    summary, _ = _session(tmp_path, steps=40, fail_step=True)
    assert summary["steps"] == 40 and summary["ended_by"] == "steps"
    assert "display 'recorder' failed on step: RuntimeError: a display bug" in caplog.text


def test_a_display_that_cannot_start_stops_the_session_before_it_moves(tmp_path):
    with pytest.raises(lila_core.LilaError, match="the recorder cannot start"):
        _session(tmp_path, fail_start=True)
    assert not (tmp_path / "session" / "steps.jsonl").exists() or read_steps(tmp_path / "session") == []


class Flooder(Recorder):
    """At its first record, submits a flood of instructions through its session, as a runaway page could."""

    takes_instructions = True  # so the session loads the language model before its first step, as for a page

    def step(self, record: dict) -> None:
        super().step(record)
        if len(self.records) == 1:
            for i in range(200):
                try:
                    self.session.submit_instruction(f"put the banana in the basket, number {i}")
                except ValueError as exc:
                    self.refused.append(str(exc))


class FlooderPlugin:
    @lila_core.hookimpl
    def register_displays(self, register):  # type: ignore[no-untyped-def]
        register("flooder", Flooder, config=RecorderConfig)


def test_a_flood_of_instructions_is_cut_and_the_loop_keeps_its_period(tmp_path, caplog):
    """200 instructions at once: at most one waits to be grounded (a newer one replaces it, logged), the newest
    is the one understood, and the loop keeps its period."""
    caplog.set_level("INFO", logger="lila.loop")
    manager = PluginManager()
    manager.add_plugin(FlooderPlugin(), "flooder-plugin")
    steps = 50
    trace = write_trace(tmp_path / "push.jsonl", [{"t": k * 0.05, "axes": [0.5, 0.0]} for k in range(steps)])
    bank = lila_core.__path__[0] + "/../robots/lila_panda_bullet/models/lila"
    data = {"robot": {"type": "cross2d", "scene": "cross"}, "input": {"type": "replay", "path": str(trace)},
            "controller": {"type": "direct"}, "grounding": {"type": "sbert", "bank": bank},
            "ui": {"type": "flooder"}, "session": {"steps": steps}, "log": {"dir": str(tmp_path / "session")}}
    summary, folder = run_session(setups.build(data, manager.registry))
    dropped = [r.getMessage() for r in caplog.records if "dropped unread" in r.getMessage()]
    assert dropped and any("(100 dropped so far)" in m for m in dropped)  # cut, and logged
    assert summary["steps"] == steps and summary["loop_period_p99_ms"] < 2 * 50  # real time, 20 Hz
    answered = [m for r in caplog.records if (m := r.getMessage()).startswith("instruction '") and "' -> " in m]
    assert "instruction 'put the banana in the basket, number 199' -> " in answered[-1]  # the newest, grounded
    assert len(answered) <= 3  # the first, perhaps the one waiting, the newest: never the flood


@pytest.mark.parametrize("bound, said", [(("--duration", "1"), "its time is up"),
                                         (("--steps", "7"), "its steps are done")])
def test_the_end_of_a_session_says_why_it_ended_not_stop(cli, tmp_path, bound, said):
    """The final ramp to rest holds the arm like a STOP; the terminal says why the session ended instead."""
    trace = write_trace(tmp_path / "t.jsonl", [{"t": i * 0.05, "axes": [0.5, 0.0]} for i in range(40)])
    res = cli("lila-run", "--robot", "cross2d", "--controller", "direct", "--input", "replay", "--set",
              f"input.path={trace}", *bound, "--ui", "terminal", "--fast", "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    assert f"session over ({said}): the arm comes to rest" in res.stderr
    assert "STOP" not in res.stderr and "no fresh input" not in res.stderr
    assert any(r.get("ramp") and "stop" in r["safety"] for r in read_steps(tmp_path / "s"))  # the ramp is a hold


def test_the_status_line_s_rate_is_the_loop_s_not_since_the_display_was_made():
    import io

    from lila_terminal.status import StatusLine

    made = time.perf_counter()
    line = StatusLine(stream=io.StringIO())
    time.sleep(2.0)  # loading, practice: before the first step
    record = {"t": 0.0, "mode": None, "gripper": False, "events": [], "safety": [], "q": [0.0, 0.0]}
    at = []
    for _ in range(12):
        at.append(time.perf_counter())
        line.step(record)
        time.sleep(0.05)
    hz = float(line.line(record, time.perf_counter()).rsplit("|", 1)[1].split()[0])
    stepping = 11 / (at[-1] - at[0])  # how fast the steps came
    assert abs(hz - stepping) < 0.15 * stepping and hz > 1.2 * 12 / (at[-1] - made)  # not since it was made


def test_a_joint_flickering_at_its_limit_is_said_once_in_a_while_not_every_step():
    """An arm pressed against a joint limit goes in and out of it step by step; its message came each time."""
    import io

    import numpy as np
    from lila_terminal.status import LIMIT_REPEAT_S, StatusLine

    out = io.StringIO()
    line = StatusLine(stream=out)
    line.q_lo, line.q_hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    for i in range(int(2 * LIMIT_REPEAT_S / 0.05) + 1):  # 10 s, the limit flag on every other step
        line.step({"t": i * 0.05, "mode": None, "gripper": False, "events": [], "q": [1.0, 0.0],
                   "safety": ["joint_limit"] if i % 2 == 0 else []})
    said = [s for s in out.getvalue().splitlines() if "at its limit" in s]
    assert len(said) == 3 and said[0].startswith("joint 1 at its limit"), said  # at 0, 5 and 10 s


def test_a_joint_braked_and_then_stopped_at_its_limit_is_one_message():
    """The filter brakes a joint before its stop and then holds it there: both are the same joint's limit."""
    import io

    import numpy as np
    from lila_terminal.status import StatusLine

    out = io.StringIO()
    line = StatusLine(stream=out)
    line.q_lo, line.q_hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    for i, q1 in enumerate([0.9, 0.95, 0.99, 1.0, 1.0]):  # joint 2 braked on its way, then at the stop; joint 1
        # nearer a stop than joint 2 at first, but driven away from it
        line.step({"t": i * 0.05, "mode": None, "gripper": False, "events": [], "q": [0.97, q1],
                   "cmd": [-0.5, 0.5], "safety": ["joint_limit"]})
    said = [s for s in out.getvalue().splitlines() if "at its limit" in s]
    assert len(said) == 1 and said[0].startswith("joint 2 at its limit"), said


def test_the_completion_notice_has_no_choices_when_the_session_ends_on_it():
    from lila_core.display import completed

    assert completed("up", advise=False) == "task complete: up"
    assert "reset to try it again" in completed("up")


def test_the_last_line_says_whether_the_task_was_done(cli, tmp_path):
    done = cli("lila-run", "--config", "setups/cross-right.yaml", "--fast", "--log", str(tmp_path / "a"), cwd=ROOT)
    cut = cli("lila-run", "--config", "setups/cross-right.yaml", "--fast", "--steps", "5", "--log",
              str(tmp_path / "b"), cwd=ROOT)
    assert done.returncode == cut.returncode == 0, done.stderr + cut.stderr
    assert "task right: complete;" in done.stderr.splitlines()[-1]
    assert "task right: not complete (" in cut.stderr.splitlines()[-1]


class Nearest(lila_core.Grounding):
    """Every utterance is the cross's "go up"."""

    def ground(self, utterance):  # type: ignore[no-untyped-def]
        return lila_core.Grounded(utterance, "go up", None, "up", 1.0, True)


def _loop(device=None, grounding=None):  # type: ignore[no-untyped-def]
    """A real session's loop, not run (cross2d, task up)."""
    from lila_cross2d.robot import Cross2D, Cross2DConfig
    from lila_cross2d.scene import CrossConfig, CrossScene
    from lila_direct.controller import DirectConfig, DirectController

    from lila_core.loop import ControlLoop, LoopOptions

    class Still(lila_core.InputDevice):
        def read(self):  # type: ignore[no-untyped-def]
            return None

    return ControlLoop(Cross2D(Cross2DConfig()), device or Still(), DirectController(DirectConfig()),
                       LoopOptions(fast=True, task="up"), scene=CrossScene(CrossConfig()), grounding=grounding)


def _status_line(device=None, grounding=None):  # type: ignore[no-untyped-def]
    """The terminal's status line started on that session's DisplaySession."""
    import io

    from lila_terminal.status import StatusLine

    from lila_core.display import DisplaySession

    line = StatusLine(stream=io.StringIO())
    line.start(DisplaySession(_loop(device, grounding), []))
    return line


RECORD = {"t": 0.0, "mode": None, "gripper": False, "events": [], "safety": [], "q": [0.0, 0.0], "task": "up"}


@pytest.mark.parametrize("grounding", [False, True])
def test_the_status_line_asks_for_an_instruction_only_where_one_is_read(grounding):
    """End-effector control reads no instruction: its status line and its pictures' captions asked for one "yet" in
    a session given its task."""
    from lila_core.pictures import PictureRecorder

    shown = _status_line(grounding=Nearest() if grounding else None).line(RECORD, time.perf_counter())
    assert ("no instruction yet" in shown) is grounding and ("task up" in shown) is not grounding, shown
    loop = _loop(grounding=Nearest() if grounding else None)
    caption = PictureRecorder(loop.robot, Path("unused"), loop=loop)._lines(1.0)
    assert caption == ["  1.0 s   no instruction yet" if grounding else "  1.0 s", "up"], caption


def test_a_disconnected_device_is_said_in_its_own_words():
    """The page's pad is disconnected until the page is open: "plug it back in" sent newcomers to a cable."""
    from lila_keyboard.device import KeyboardConfig, KeyboardInput
    from lila_web.pad import PadConfig, WebPad

    for device, words in ((None, "disconnected: plug it back in"), (WebPad(PadConfig()), "open the operator's page"),
                          (KeyboardInput(KeyboardConfig()), "its terminal closed")):
        line = _status_line(device)
        line.step({**RECORD, "safety": ["input_disconnected"]})
        assert words in line.stream.getvalue(), line.stream.getvalue()
