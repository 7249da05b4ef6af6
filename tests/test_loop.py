"""The control loop and the session folder, through lila-run and with in-test components."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import numpy as np
import pytest
from conftest import BIN, ROOT, read_steps, write_trace
from lila_cross2d.robot import Cross2D, Cross2DConfig
from lila_cross2d.scene import CrossConfig, CrossScene
from lila_direct.controller import DirectConfig, DirectController

from lila_core import Command, Controller, Grounded, Grounding, InputDevice, InputFrame, LilaError
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.safety import SafetyConfig
from lila_core.session import SessionLog

STEP_FIELDS = {"t", "q", "axes", "events", "mode", "instruction", "exemplar", "similarity", "cmd", "cmd_safe",
               "gripper", "safety"}
SUMMARY_FIELDS = {"steps", "duration_s", "loop_hz_mean", "loop_period_p99_ms", "safety_events", "task",
                  "subtasks"}


CROSS = ("--config", "setups/cross-right.yaml")


def test_cross_session_reaches_its_goal(cli, tmp_path):
    res = cli("lila-run", *CROSS, "--json", "--log", str(tmp_path / "s"), cwd=ROOT)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert SUMMARY_FIELDS <= set(summary)
    assert summary["task"] == "right" and summary["subtasks"] == {"complete": True}
    steps = read_steps(tmp_path / "s")
    # 4 s of real time at 20 Hz: 80 steps. A loaded machine loses one when the first step's one-time work re-anchors
    # the schedule (excused from the warning), and more only with the loop saying it fell behind
    n = len(steps)
    behind = any("falling behind" in w for w in summary["warnings"])
    assert n == summary["steps"] and (n in (79, 80) or (behind and n >= 76)), (n, summary["warnings"])
    assert all(STEP_FIELDS <= set(s) for s in steps)
    on_disk = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert on_disk["steps"] == summary["steps"] and (tmp_path / "s" / "setup.yaml").exists()


def test_steps_bound_and_existing_folder_is_never_overwritten(cli, tmp_path):
    for _ in range(2):
        assert cli("lila-run", *CROSS, "--steps", "40", "--log", str(tmp_path / "s"), cwd=ROOT).returncode == 0
    steps = read_steps(tmp_path / "s")
    assert len([s for s in steps if not s.get("ramp")]) == 40
    nested = [p for p in (tmp_path / "s").iterdir() if p.is_dir()]
    # the second run in a folder of its own, its 40 steps there (the ramp to rest after them runs in real time:
    # its length follows the machine's load)
    assert len(nested) == 1 and len([s for s in read_steps(nested[0]) if not s.get("ramp")]) == 40


def test_a_session_ended_while_moving_logs_its_ramp_and_ends_at_rest(cli, tmp_path):
    """The step bound stops a moving robot through the acceleration ramp, and the log shows every ramp step."""
    res = cli("lila-run", *CROSS, "--steps", "30", "--json", "--log", str(tmp_path / "s"), cwd=ROOT)
    assert res.returncode == 0, res.stderr
    summary, steps = json.loads(res.stdout), read_steps(tmp_path / "s")
    ramp = [s for s in steps if s.get("ramp")]
    assert len(steps) == summary["steps"] + summary["ramp_steps"] and len(ramp) == summary["ramp_steps"] >= 2
    assert steps[-1]["ramp"] and not any(steps[-1]["cmd_safe"]) and summary["final_speed"] == 0.0
    speeds = [np.asarray(s["cmd_safe"]) for s in steps]
    dv_max = 5.0 / 20 + 1e-9  # the default acceleration limit over one period
    assert all(np.abs(b - a).max() <= dv_max for a, b in zip(speeds, speeds[1:]))


def test_real_time_is_paced(cli, tmp_path):
    start = time.monotonic()
    res = cli("lila-run", *CROSS, "--duration", "0.5", "--set", "session.fast=false", "--json", "--log",
              str(tmp_path / "s"), cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert time.monotonic() - start >= 0.5
    summary = json.loads(res.stdout)
    assert 10 <= summary["steps"] <= 11 and summary["wall_s"] >= 0.45


def _real_time_session(tmp_path, seconds: float = 30):
    trace = write_trace(tmp_path / "t.jsonl", [{"t": i * 0.05, "axes": [0.3, 0.2]} for i in range(int(seconds * 20))])
    folder = tmp_path / "s"
    proc = subprocess.Popen([str(BIN / "lila-run"), "--robot", "cross2d", "--controller", "direct",
                             "--input", "replay", "--set", f"input.path={trace}",
                             "--set", "session.fast=false", "--duration", str(seconds), "--log", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        if (folder / "steps.jsonl").exists() and len((folder / "steps.jsonl").read_text().splitlines()) > 10:
            break
        time.sleep(0.05)
    return proc, folder


def test_ctrl_c_ends_cleanly_with_the_robot_stopped(tmp_path):
    proc, folder = _real_time_session(tmp_path)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err  # interrupted, not a success: what shells expect of Ctrl-C
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended_by"] == "interrupted" and summary["final_speed"] == 0.0
    steps = read_steps(folder)
    assert len(steps) == summary["steps"] + summary["ramp_steps"] and summary["steps"] > 10
    assert not any(steps[-1]["cmd_safe"])  # the log ends at rest


def test_sigterm_ends_like_ctrl_c_with_the_ramp_and_the_summary(tmp_path):
    """`timeout`, a service manager or `kill` send SIGTERM: the session ends as at Ctrl-C, never without its
    summary (a newcomer's `timeout 300 lila-run ...` left a folder without one)."""
    proc, folder = _real_time_session(tmp_path)
    before = len(read_steps(folder))
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=20)
    assert proc.returncode == 130, err
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["ended_by"] == "interrupted" and summary["final_speed"] == 0.0 and summary["steps"] >= before


def test_killed_session_keeps_every_step(tmp_path):
    proc, folder = _real_time_session(tmp_path)
    proc.kill()
    proc.wait(timeout=10)
    steps = read_steps(folder)  # every line parses: nothing half-written
    assert len(steps) > 10 and not (folder / "summary.json").exists()


class Scripted(InputDevice):
    """In-test device: frames from a list, None for silence, exceptions when asked."""

    def __init__(self, script):
        self.script, self.i = list(script), 0

    def read(self):
        item = self.script[min(self.i, len(self.script) - 1)]
        self.i += 1
        if isinstance(item, Exception):
            raise item
        if item == "unplugged":
            self.connected = False
            return None
        return item


class Flaky(Controller):
    """Raises on every third call, returns garbage on every fifth."""

    def __init__(self):
        self.calls = 0

    def act(self, state, frame, grounded):
        self.calls += 1
        if self.calls % 3 == 0:
            raise RuntimeError("solver diverged")
        if self.calls % 5 == 0:
            return "not a command"
        return Command(joint_velocity=np.array([0.2, 0.0]))

    preview = act


def loop(device, controller=None, steps=30, folder=None, fast=True, **opts):
    robot = Cross2D(Cross2DConfig())
    controller = controller or DirectController(DirectConfig())
    log = SessionLog(folder) if folder else None
    return ControlLoop(robot, device, controller, LoopOptions(fast=fast, steps=steps, **opts),
                       scene=CrossScene(CrossConfig()), session_log=log), robot


def test_controller_faults_give_zero_and_the_session_goes_on(tmp_path):
    lp, _ = loop(Scripted([InputFrame(axes=(1.0, 0.0))]), Flaky(), steps=30, folder=tmp_path)
    summary = lp.run()
    assert summary["steps"] == 30 and summary["safety_events"]["controller_fault"] == 14  # calls divisible by 3 or 5
    faulty = [s for s in read_steps(tmp_path) if "controller_fault" in s["safety"]]
    assert faulty and all(s["cmd"] is None for s in faulty)
    assert any("solver diverged" in w for w in summary["warnings"])


def test_device_errors_and_unplugging_stop_the_robot():
    frames = [InputFrame(axes=(1.0, 1.0))] * 10 + [OSError("device vanished")] * 5 + ["unplugged"]
    lp, robot = loop(Scripted(frames), steps=40)
    summary = lp.run()
    assert summary["safety_events"]["input_disconnected"] >= 25
    assert summary["safety_events"]["stale_input"] >= 20
    assert np.all(robot.state().dq == 0)


def test_reset_returns_home_and_gripper_toggles(tmp_path):
    frames = ([InputFrame(axes=(1.0, 0.0))] * 10 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"gripper"}))]
              + [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + [InputFrame(axes=(0.0, 0.0))] * 5)
    lp, robot = loop(Scripted(frames), steps=16, folder=tmp_path)
    lp.run()
    steps = read_steps(tmp_path)
    assert steps[10]["q"][0] > 0.1 and steps[10]["gripper"] is True
    assert steps[12]["q"] == [0.0, 0.0] and steps[12]["gripper"] is False


def test_task_completion_can_end_the_session():
    lp, _ = loop(Scripted([InputFrame(axes=(0.0, 1.0))]), steps=500, task="up", stop_on_complete=True)
    summary = lp.run()
    assert summary["ended_by"] == "complete" and summary["subtasks"] == {"complete": True}
    assert summary["steps"] < 100


def test_an_error_mid_session_ramps_to_rest_and_keeps_the_log(tmp_path):
    """An observer (or a scene, or the robot) that raises ends the session, through the ramp, all logged."""
    lp, robot = loop(Scripted([InputFrame(axes=(1.0, 1.0))]), steps=200, folder=tmp_path)

    def breaks(now):
        if now >= 1.0:
            raise RuntimeError("display crashed")
    lp.observers.append(breaks)
    with pytest.raises(LilaError, match="display crashed"):
        lp.run()
    steps = read_steps(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ended_by"] == "error" and summary["ramp_steps"] >= 2 and steps[-1]["ramp"]
    assert not any(steps[-1]["cmd_safe"]) and summary["final_speed"] == 0.0
    speeds = [np.asarray(s["cmd_safe"]) for s in steps]
    assert all(np.abs(b - a).max() <= 5.0 / 20 + 1e-9 for a, b in zip(speeds, speeds[1:]))


class Slow(Controller):
    """Takes longer than a control period (50 ms) on every call."""

    def act(self, state, frame, grounded):
        time.sleep(0.06)
        return Command(joint_velocity=np.array([0.2, 0.0]))

    preview = act


def test_a_slow_controller_is_counted_in_fast_mode_and_a_fault_in_real_time():
    """Simulated time: the overrun is reported and the command kept (a study repeats whatever the machine's
    load); real time: the arm cannot wait, so the step commands zero."""
    lp, _ = loop(Scripted([InputFrame(axes=(1.0, 0.0))]), Slow(), steps=4)
    summary = lp.run()
    assert summary["overruns"] == 4 and "controller_fault" not in summary["safety_events"]
    assert any("counted" in w for w in summary["warnings"])
    lp, _ = loop(Scripted([InputFrame(axes=(1.0, 0.0))]), Slow(), steps=4, fast=False)
    summary = lp.run()
    assert summary["overruns"] == 4 and summary["safety_events"]["controller_fault"] == 4
    assert any("deadline" in w for w in summary["warnings"])


def test_a_robot_that_cannot_teleport_goes_home_through_the_filter(tmp_path):
    """A real arm's reset is a motion: ramped, within the limits, logged, ending at the home pose."""
    frames = [InputFrame(axes=(1.0, 1.0))] * 20 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + \
        [InputFrame(axes=(0.0, 0.0))]
    lp, robot = loop(Scripted(frames), steps=120, folder=tmp_path)
    robot.can_teleport, robot.home = False, np.zeros(2)
    teleports = []
    original = robot.reset
    robot.reset = lambda seed=None: teleports.append(seed) or original(seed)
    lp.run()
    steps = read_steps(tmp_path)
    assert teleports == []  # never: taken as it is at the start, homed through the filter on reset
    after = steps[21:]
    assert np.abs(np.asarray(steps[20]["q"])).max() > 0.2 and np.abs(np.asarray(after[-1]["q"])).max() < 0.02
    speeds = np.array([s["cmd_safe"] for s in steps])
    assert np.all(np.abs(np.diff(speeds, axis=0)) <= 5.0 / 20 + 1e-9)


def test_an_arm_blocked_on_its_way_home_is_given_back_to_the_stick(tmp_path):
    """Homing that stops getting closer (a joint blocked) is given up on after HOMING_PATIENCE_S, said once,
    and the stick moves the arm again."""
    from lila_core.homing import HOMING_PATIENCE_S

    frames = [InputFrame(axes=(1.0, 1.0))] * 20 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + \
        [InputFrame(axes=(0.0, 0.0))] * 70 + [InputFrame(axes=(0.0, 1.0))] * 20
    lp, robot = loop(Scripted(frames), steps=120, folder=tmp_path)
    robot.can_teleport, robot.home = False, np.zeros(2)
    blocked = robot.step

    def step(dt):  # type: ignore[no-untyped-def]
        blocked(dt)
        robot.q[0] = max(robot.q[0], 0.3)  # something in the way: joint 1 cannot go below 0.3

    robot.step = step
    summary = lp.run()
    steps = read_steps(tmp_path)
    assert any("stopped short of its home pose" in w for w in summary["warnings"])
    given_up = next(i for i, r in enumerate(steps) if i > 21 and not np.any(r["cmd"]))
    assert (given_up - 21) / 20 < 1.0 + HOMING_PATIENCE_S + 0.5  # homing (about 0.6 s here), then patience
    assert steps[-1]["q"][1] > 0.2  # the stick's last push moved joint 2 again


def test_a_robot_fault_latches_a_stop_that_one_reset_recovers(tmp_path):
    """A robot that stops a motion itself (RobotBackend.fault) holds the arm with the filter's stop, said once
    with its own words; one reset asks it to recover (never before), and the arm moves again."""
    frames = [InputFrame(axes=(1.0, 0.0))] * 10 + [InputFrame(axes=(1.0, 0.0))] * 20 + \
        [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + [InputFrame(axes=(1.0, 0.0))] * 19
    lp, robot = loop(Scripted(frames), steps=50, folder=tmp_path)
    robot.can_teleport, robot.home = False, None
    steps_seen, recovered = [0], []
    robot.fault = lambda: "cartesian_reflex: a collision" if steps_seen[0] >= 10 and not recovered else None
    robot.recover = lambda: recovered.append(steps_seen[0])
    lp.observers.append(lambda now: steps_seen.__setitem__(0, steps_seen[0] + 1))
    summary = lp.run()
    steps = read_steps(tmp_path)
    assert recovered == [30]  # on the reset, once
    held = steps[11:30]
    assert all("robot_fault" in r["safety"] for r in held) and not np.any(held[-1]["cmd_safe"])
    assert "robot_fault" not in steps[31]["safety"]  # one reset was enough
    assert any(np.any(r["cmd_safe"]) for r in steps[31:])  # and the arm moves again
    said = [w for w in summary["warnings"] if "cartesian_reflex" in w]
    assert len(said) == 1 and "press reset to recover" in said[0]


def test_a_real_arm_never_runs_in_simulated_time():
    from lila_core.assemble import robot_and_scene
    from lila_core.errors import ConfigError
    from lila_core.plugins import Component, PluginManager

    class RealArm(Cross2D):
        can_teleport = False

    registry = PluginManager().registry
    registry.add(Component("robots", "real-arm", RealArm, Cross2DConfig, "a test"))
    with pytest.raises(ConfigError, match="is a real arm; this tool runs simulated worlds"):
        robot_and_scene(registry, None, "real-arm")


def test_the_filter_ramps_within_what_the_arm_follows():
    """RobotLimits.ddq_max below the filter's own acceleration (a real arm's driver limits its stream): the
    filter's ramp and its braking before the joint limits use it."""
    from lila_core import RobotLimits, RobotState
    from lila_core.safety import SafetyFilter

    limits = RobotLimits(np.array([-1.0, -1.0]), np.array([1.0, 1.0]), np.array([2.0, 2.0]), ddq_max=2.0)
    flt = SafetyFilter(SafetyConfig(), limits, 0.05, lambda: 0.0)
    flt.note_input(InputFrame(axes=(1.0, 0.0), t=0.0))
    state = RobotState(q=np.zeros(2), dq=np.zeros(2), ee_pose=np.zeros(7), gripper=0.0, t=0.0)
    first = flt.filter(Command(joint_velocity=np.array([1.0, 0.0])), state).command.joint_velocity
    assert first[0] == pytest.approx(2.0 * 0.05)  # not the filter's default 5 rad/s^2


class Grounds(Grounding):
    """Grounds every utterance to one task, as a mistaken retrieval would."""

    def __init__(self, task):
        self.task = task

    def ground(self, utterance):
        return Grounded(utterance, "go right", np.zeros(4), self.task, 0.9, True)


def test_a_mis_grounded_request_is_never_scored_as_another_tasks_success():
    """The person meant "up"; the request grounded to "right", and the trace drives right: with the task
    fixed to the intent (as studies do), "right" reached is not a success."""
    right = [InputFrame(axes=(1.0, 0.0))]
    for fixed, expected in ((True, False), (False, True)):
        lp, _ = loop(Scripted(right), steps=60, task="up", instruction="go up", fixed_task=fixed)
        lp.grounding = Grounds("right")
        summary = lp.run()
        assert summary["task"] == ("up" if fixed else "right")
        assert summary["subtasks"]["complete"] is expected


def test_a_robot_that_cannot_teleport_nor_go_home_is_never_reset(tmp_path):
    """At the start the arm is taken where it is; a reset clears STOP and says why the arm stays put."""
    frames = [InputFrame(axes=(1.0, 0.0))] * 10 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"stop"}))] + \
        [InputFrame(axes=(0.0, 0.0))] * 30 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + \
        [InputFrame(axes=(0.0, 0.0))]
    lp, robot = loop(Scripted(frames), steps=60, folder=tmp_path)
    robot.can_teleport = False
    robot.q = np.array([0.3, -0.2])
    robot.reset = lambda seed=None: pytest.fail("reset() moves the arm outside the filter")
    summary = lp.run()
    assert any("cannot teleport and has no home pose; the arm stays where it is" in w for w in summary["warnings"])
    steps = read_steps(tmp_path)
    assert "stop" in steps[40]["safety"] and "stop" not in steps[42]["safety"]  # the reset cleared STOP
    assert robot.state().q[0] > 0.3  # it moved only through its commands, from where it was


class SlowStep(Cross2D):
    """A backend whose step takes half a control period, as a real arm's driver waiting for its cycle may."""

    def step(self, dt):
        time.sleep(dt / 2)
        super().step(dt)


def test_a_real_time_ramp_takes_the_periods_the_filter_assumes():
    frames = [InputFrame(axes=(1.0, 1.0))]
    robot = SlowStep(Cross2DConfig())
    lp = ControlLoop(robot, Scripted(frames), DirectController(DirectConfig()),
                     LoopOptions(fast=False, steps=10, safety=SafetyConfig(max_joint_accel=1.0)),
                     scene=CrossScene(CrossConfig()))
    ramp_started = []
    original = lp._ramp_down
    lp._ramp_down = lambda state, anchor: ramp_started.append(time.perf_counter()) or original(state, anchor)
    lp.run()
    took = time.perf_counter() - ramp_started[0]
    expected = lp.ramp_steps * lp.period
    assert lp.ramp_steps >= 3 and lp.final_speed == 0.0
    # each ramp step keeps the schedule: about ramp_steps × dt, not (dt + step) per step as a sleep gave
    assert expected * 0.8 <= took <= expected * 1.25, (took, expected)


class SlowToOpen(Scripted):
    def open(self):
        time.sleep(0.3)


def test_a_slow_device_open_takes_no_session_time():
    lp = ControlLoop(Cross2D(Cross2DConfig()), SlowToOpen([InputFrame(axes=(0.5, 0.0))]),
                     DirectController(DirectConfig()), LoopOptions(fast=False, duration_s=0.5),
                     scene=CrossScene(CrossConfig()))
    summary = lp.run()
    assert summary["steps"] >= 9  # 10 periods of 50 ms; before, the open ate 6 of them


def test_a_newer_instruction_a_refusal_or_a_stop_cancels_a_waiting_set_up():
    lp, _ = loop(Scripted([InputFrame(axes=(1.0, 0.0))]), steps=5, task="up")
    lp.arranged_for = "up"
    asked = Grounded("go right", "go right", None, "right", 0.9, True)
    lp.set_grounded(asked)
    assert lp.set_up.pending == "right"
    lp.set_grounded(Grounded("no, don't", None, None, None, 0.0, False, reason="negated", kind="negated"))
    assert lp.set_up.pending is None  # the person said something newer
    lp.set_grounded(asked)
    lp.set_grounded(Grounded("go up", "go up", None, "up", 0.9, True))
    assert lp.set_up.pending is None and lp.task == "up"  # back to the task the scene is laid out for


class CtrlC(Scripted):
    """Presses Ctrl-C (a real SIGINT to this process) at its tenth read."""

    def read(self):
        if self.i == 10:
            os.kill(os.getpid(), signal.SIGINT)
        return super().read()


class Term(Scripted):
    """Sends this process SIGTERM at its tenth read."""

    def read(self):
        if self.i == 10:
            os.kill(os.getpid(), signal.SIGTERM)
        return super().read()


def test_ctrl_c_ends_the_session_at_the_next_step_and_the_handler_is_put_back():
    before, term_before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    lp, _ = loop(CtrlC([InputFrame(axes=(0.5, 0.0))]), steps=200)
    summary = lp.run()
    assert summary["ended_by"] == "interrupted" and summary["steps"] == 11  # the step it came in finished
    assert summary["final_speed"] == 0.0 and signal.getsignal(signal.SIGINT) is before
    lp, _ = loop(Term([InputFrame(axes=(0.5, 0.0))]), steps=200, on_sigterm=True)  # a session of its own process
    summary = lp.run()
    assert summary["ended_by"] == "interrupted" and summary["steps"] == 11
    assert signal.getsignal(signal.SIGTERM) is term_before  # SIGTERM's handler is put back too


def test_an_ignored_ctrl_c_stays_ignored():
    before = signal.signal(signal.SIGINT, signal.SIG_IGN)  # e.g. a session started in the background
    try:
        lp, _ = loop(CtrlC([InputFrame(axes=(0.5, 0.0))]), steps=30)
        assert lp.run()["ended_by"] == "steps"
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, before)


class OnceSlow(Cross2D):
    """A backend whose step ``slow_at`` (1-based) takes three control periods."""

    def __init__(self, config, slow_at: int):
        super().__init__(config)
        self.slow_at, self.calls = slow_at, 0

    def step(self, dt):
        self.calls += 1
        if self.calls == self.slow_at:
            time.sleep(3 * dt)
        super().step(dt)


def test_only_a_late_step_after_the_first_says_the_loop_is_falling_behind():
    """The first step does a session's one-time work (the first frame drawn, the first decode): its overrun is
    absorbed without the alarm a newcomer's page opened with; a later one is said."""
    said = {}
    for slow_at in (1, 3):
        lp = ControlLoop(OnceSlow(Cross2DConfig(), slow_at), Scripted([InputFrame(axes=(0.5, 0.0))]),
                         DirectController(DirectConfig()), LoopOptions(fast=False, steps=6),
                         scene=CrossScene(CrossConfig()))
        said[slow_at] = any("falling behind" in w for w in lp.run()["warnings"])
    assert said == {1: False, 3: True}


def test_a_display_s_reset_on_a_real_arm_neither_recovers_nor_homes_and_says_what_to_press(tmp_path):
    """On an arm that cannot teleport, a display's reset (a page's button, any script on its link) clears
    nothing: the fault stays latched, libfranka-style recovery is not run, the arm is not driven home, and the
    record says what to press. A reset typed at the terminal (the console) is the person's own, and does."""
    from lila_core.loop import RESET_AT_THE_ARM, RESET_ONLY_STOP

    frames = [InputFrame(axes=(1.0, 0.0))] * 10 + [InputFrame(axes=(0.0, 0.0))]
    lp, robot = loop(Scripted(frames), steps=80, folder=tmp_path)
    robot.can_teleport, robot.home = False, np.zeros(2)
    count, recovered = [0], []
    robot.fault = lambda: "joint_position_limits_violation" if count[0] >= 12 and not recovered else None
    robot.recover = lambda: recovered.append(count[0])

    def presses(now):  # type: ignore[no-untyped-def]
        count[0] += 1
        if count[0] in (20, 25):
            lp.post_event("reset")  # a display's Reset
        if count[0] == 40:
            lp._console_line(" Reset ")  # typed at the terminal, as the console hands it over
    lp.observers.append(presses)
    summary = lp.run()
    steps = read_steps(tmp_path)
    assert recovered == [40]  # never on the display's resets; once on the terminal's
    refused = [i for i, r in enumerate(steps) if r.get("notice") == RESET_AT_THE_ARM + RESET_ONLY_STOP]
    assert all("reset" not in steps[i] for i in refused)  # a refused reset is no reset (a recording's stretches)
    assert refused == [20, 25] and all("robot_fault" in steps[i]["safety"] for i in range(13, 40))
    assert steps[39]["q"][0] > 0.2 and steps[39]["q"] == steps[15]["q"]  # the display's reset drove it nowhere
    assert steps[40]["reset"].startswith("reset: the arm goes home")
    assert max(abs(q) for q in steps[-1]["q"]) < 0.02 and "robot_fault" not in steps[-1]["safety"]
    assert summary["ended_by"] == "steps"


def test_a_display_s_reset_on_a_simulator_still_resets(tmp_path):
    frames = [InputFrame(axes=(1.0, 0.0))] * 10 + [InputFrame(axes=(0.0, 0.0))]
    lp, robot = loop(Scripted(frames), steps=20, folder=tmp_path)
    lp.observers.append(lambda now: lp.post_event("reset") if abs(now - 0.6) < 1e-9 else None)
    lp.run()
    steps = read_steps(tmp_path)
    assert steps[12]["q"][0] > 0.2 and steps[13]["reset"].startswith("reset: the arm is home")
    assert steps[13]["q"] == [0.0, 0.0]


class HandWatcher(Cross2D):
    """Keeps the gripper command of every apply(): None means the hand is left as it is."""

    def __init__(self, config):  # type: ignore[no-untyped-def]
        super().__init__(config)
        self.hand: list[bool | None] = []

    def apply(self, command):  # type: ignore[no-untyped-def]
        self.hand.append(command.gripper)
        super().apply(command)


@pytest.mark.parametrize("teleports", [True, False])
def test_a_session_never_commands_the_hand_until_the_person_does(teleports):
    """A real hand holding something at the start keeps it: no 'open' is sent at the first step, nor at the
    end, until the gripper key is pressed; from then on the loop's gripper state is sent every step."""
    frames = [InputFrame(axes=(0.5, 0.0))] * 10 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"gripper"}))] + \
        [InputFrame(axes=(0.0, 0.0))]
    robot = HandWatcher(Cross2DConfig())
    robot.can_teleport, robot.home = teleports, np.zeros(2)
    lp = ControlLoop(robot, Scripted(frames), DirectController(DirectConfig()), LoopOptions(fast=True, steps=20))
    lp.run()
    assert robot.hand[:10] == [None] * 10 and robot.hand[10:20] == [True] * 10

    robot = HandWatcher(Cross2DConfig())
    robot.can_teleport, robot.home = teleports, np.zeros(2)
    lp = ControlLoop(robot, Scripted([InputFrame(axes=(0.5, 0.0))]), DirectController(DirectConfig()),
                     LoopOptions(fast=True, steps=10))
    lp.run()
    assert robot.hand and set(robot.hand) == {None}  # the ramp to rest and the final hold included


class SlowReset(Cross2D):
    """A simulator whose reset takes longer than the input timeout (a scene laid out again in real time)."""

    def reset(self, seed=None):  # type: ignore[no-untyped-def]
        time.sleep(0.25)
        return super().reset(seed)


def test_a_slow_reset_is_not_read_as_the_device_s_silence():
    """In real time, the step of a reset that took 0.25 s is not 'no fresh input from the device': the device
    gave its frame that step; the time was the session's own, and the loop is not "falling behind" for it."""
    frames = [InputFrame(axes=(0.5, 0.0))] * 5 + [InputFrame(axes=(0.0, 0.0), events=frozenset({"reset"}))] + \
        [InputFrame(axes=(0.0, 0.0))]
    robot = SlowReset(Cross2DConfig())
    lp = ControlLoop(robot, Scripted(frames), DirectController(DirectConfig()), LoopOptions(fast=False, steps=12))
    summary = lp.run()
    assert "stale_input" not in summary["safety_events"], summary["safety_events"]
    assert not any("falling behind" in w for w in summary["warnings"]), summary["warnings"]


def test_a_display_s_reset_never_clears_a_stop_on_a_real_arm(tmp_path):
    """A page's STOP latches at once; its reset on an arm that cannot teleport leaves the STOP latched (only
    the person's own reset, from the device, clears it)."""
    frames = [InputFrame(axes=(1.0, 0.0))] * 20 + [InputFrame(axes=(1.0, 0.0), events=frozenset({"reset"}))] + \
        [InputFrame(axes=(1.0, 0.0))]
    lp, robot = loop(Scripted(frames), steps=30, folder=tmp_path)
    robot.can_teleport, robot.home = False, None
    count = [0]

    def presses(now):  # type: ignore[no-untyped-def]
        count[0] += 1
        if count[0] == 5:
            lp.post_event("stop")
        if count[0] == 10:
            lp.post_event("reset")
    lp.observers.append(presses)
    lp.run()
    steps = read_steps(tmp_path)
    assert all("stop" in steps[i]["safety"] for i in range(5, 20)) and "notice" in steps[10]
    assert "stop" not in steps[21]["safety"] and np.any(steps[25]["cmd_safe"])  # the device's reset did
