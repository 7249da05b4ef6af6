"""The safety filter, rule by rule with an injectable clock, and property tests over hostile commands."""
from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest
from conftest import make_dist, read_steps, run, write_trace
from hypothesis import given, settings
from hypothesis import strategies as st

from lila_core import Command, InputFrame, RobotLimits, RobotState
from lila_core.safety import SafetyConfig, SafetyFilter

PANDA_DQ = np.array([2.175] * 4 + [2.61] * 3)
PANDA_QMIN = np.array([-2.9, -1.76, -2.9, -3.07, -2.9, -0.02, -2.9])
PANDA_QMAX = np.array([2.9, 1.76, 2.9, -0.07, 2.9, 3.75, 2.9])
HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
PERIOD = 0.05


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def state(q=HOME) -> RobotState:
    q = np.asarray(q, dtype=float)
    return RobotState(q=q, dq=np.zeros_like(q), ee_pose=np.zeros(7), gripper=0.08, t=0.0)


def make(jacobian=None, teleports: bool = True, **cfg) -> tuple[SafetyFilter, FakeClock]:
    clock = FakeClock()
    limits = RobotLimits(q_min=PANDA_QMIN, q_max=PANDA_QMAX, dq_max=PANDA_DQ, jacobian=jacobian)
    return SafetyFilter(SafetyConfig(**cfg), limits, PERIOD, clock, teleports=teleports), clock


def fresh(f: SafetyFilter, clock: FakeClock, axes=(0.0, 0.0), events=()) -> None:
    f.note_input(InputFrame(axes=tuple(axes), events=frozenset(events)))


def settle(f, clock, v, n=40, q=HOME):
    """Run n steps of fresh input and command v; returns the last output."""
    out = None
    for _ in range(n):
        clock.t += PERIOD
        fresh(f, clock)
        out = f.filter(Command(joint_velocity=np.asarray(v, dtype=float)), state(q))
    return out


def test_speed_scaled_uniformly_keeping_direction():
    f, clock = make()
    v = np.array([10.0, 5.0, 0, 0, 0, 0, 1.0])
    out = settle(f, clock, v).command.joint_velocity
    cap = 0.5 * PANDA_DQ
    assert np.all(np.abs(out) <= cap + 1e-9)
    assert np.isclose(out[0], cap[0])  # the limiting joint is at its cap
    np.testing.assert_allclose(out / np.linalg.norm(out), v / np.linalg.norm(v), atol=1e-9)


def test_max_joint_speed_caps_every_joint():
    f, clock = make(max_joint_speed=0.3)
    out = settle(f, clock, np.full(7, 5.0)).command.joint_velocity
    assert np.all(np.abs(out) <= 0.3 + 1e-9) and np.isclose(out.max(), 0.3)


def test_acceleration_ramps_start_and_stop():
    f, clock = make()
    dv = 5.0 * PERIOD
    first = settle(f, clock, np.full(7, 1.0), n=1)
    assert "accel_limit" in first.events
    assert np.all(np.abs(first.command.joint_velocity) <= dv + 1e-9)
    settle(f, clock, np.full(7, 1.0))
    previous = f.previous.copy()
    stop = settle(f, clock, np.zeros(7), n=1).command.joint_velocity
    assert np.all(np.abs(stop - previous) <= dv + 1e-9) and np.any(stop != 0)  # a ramp, not a step


def test_stale_input_ramps_to_zero():
    f, clock = make()
    settle(f, clock, np.full(7, 1.0))
    speeds = []
    for _ in range(10):
        clock.t += PERIOD  # no note_input: the device went silent
        out = f.filter(Command(joint_velocity=np.full(7, 1.0)), state())
        speeds.append(np.abs(out.command.joint_velocity).max())
    assert "stale_input" in out.events
    assert speeds[-1] == 0.0
    assert all(a >= b for a, b in zip(speeds, speeds[1:]))


def test_timeout_is_configurable():
    f, clock = make(input_timeout_s=0.5)
    fresh(f, clock)
    clock.t = 0.4
    assert "stale_input" not in f.filter(Command(joint_velocity=np.zeros(7)), state()).events
    clock.t = 0.6
    assert "stale_input" in f.filter(Command(joint_velocity=np.zeros(7)), state()).events


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_nonfinite_command_latches_until_reset(bad):
    f, clock = make()
    settle(f, clock, np.full(7, 0.5))
    v = np.full(7, 0.5)
    v[3] = bad
    out = settle(f, clock, v, n=1)
    assert "nonfinite" in out.events and np.all(np.isfinite(out.command.joint_velocity))
    out = settle(f, clock, np.full(7, 0.5), n=20)  # good commands again: still latched
    assert "nonfinite" in out.events and not np.any(out.command.joint_velocity)
    clock.t += PERIOD
    fresh(f, clock, events=("reset",))
    out = f.filter(Command(joint_velocity=np.full(7, 0.5)), state())
    assert "nonfinite" not in out.events and np.any(out.command.joint_velocity)


def test_nonfinite_input_axes_latch():
    f, clock = make()
    clock.t = 0.05
    fresh(f, clock, axes=(np.nan, 0.0))
    out = f.filter(Command(joint_velocity=np.full(7, 0.5)), state())
    assert "nonfinite" in out.events and not np.any(out.command.joint_velocity)


def test_stop_event_latches_until_reset():
    f, clock = make()
    settle(f, clock, np.full(7, 0.5))
    clock.t += PERIOD
    fresh(f, clock, events=("stop",))
    out = f.filter(Command(joint_velocity=np.full(7, 0.5)), state())
    assert "stop" in out.events
    out = settle(f, clock, np.full(7, 0.5), n=20)
    assert "stop" in out.events and not np.any(out.command.joint_velocity)
    assert out.command.gripper is None  # no gripper change while latched


def test_controller_fault_and_wrong_length_give_zero():
    f, clock = make()
    clock.t = 0.05
    fresh(f, clock)
    assert "controller_fault" in f.filter(None, state()).events
    out = f.filter(Command(joint_velocity=np.ones(3)), state())
    assert "controller_fault" in out.events and out.command.joint_velocity.shape == (7,)
    assert not np.any(out.command.joint_velocity)


def test_a_fast_command_far_from_the_limits_is_the_speed_limit_s_not_a_joint_limit():
    """A decoder asking for several rad/s at home: the speed limit slows it; no joint is at a limit, and the
    person must not be told one is. Near a limit, the same command is held back by that joint: said."""
    f, clock = make()
    fast = np.array([3.6, -3.0, 0.0, -1.2, -2.8, -0.8, 0.0])
    out = settle(f, clock, fast)
    assert "speed_limit" in out.events and "joint_limit" not in out.events
    q = HOME.copy()
    q[0] = PANDA_QMAX[0] - 0.3  # room for 0.2 rad before the margin: the brake is tighter than the speed cap
    f, clock = make()
    assert "joint_limit" in settle(f, clock, fast, n=1, q=q).events


def test_joint_near_limit_moves_only_away():
    f, clock = make()
    q = HOME.copy()
    q[0] = PANDA_QMAX[0] - 0.05  # inside the margin
    toward = np.zeros(7)
    toward[0] = 1.0
    out = settle(f, clock, toward, q=q)
    assert out.command.joint_velocity[0] == 0.0 and "joint_limit" in out.events
    out = settle(f, clock, -toward, q=q)
    assert out.command.joint_velocity[0] < 0


def test_braking_stops_at_the_margin_with_a_ramp():
    """Integrating the output: the joint never enters the margin, and never decelerates faster than allowed."""
    f, clock = make()
    q = HOME.copy()
    v = np.zeros(7)
    v[0] = 5.0
    prev = np.zeros(7)
    for _ in range(200):
        clock.t += PERIOD
        fresh(f, clock)
        out = f.filter(Command(joint_velocity=v), state(q)).command.joint_velocity
        assert np.all(np.abs(out - prev) <= 5.0 * PERIOD + 1e-9)
        prev = out
        q = q + out * PERIOD
    assert q[0] <= PANDA_QMAX[0] - 0.1 + 1e-9
    assert q[0] > PANDA_QMAX[0] - 0.1 - 0.05  # and it got close: braking is not over-cautious


def test_end_effector_speed_through_the_jacobian():
    jac = np.zeros((6, 7))
    jac[0, 0] = 1.0  # joint 0 moves the tip along x at 1 m/s per rad/s
    jac[3, 1] = 2.0
    f, clock = make(jacobian=lambda s: jac)
    out = settle(f, clock, np.array([1.0, 0, 0, 0, 0, 0, 0]))
    twist = jac @ out.command.joint_velocity
    assert np.isclose(np.linalg.norm(twist[:3]), 0.25) and "ee_speed_limit" in out.events
    out = settle(f, clock, np.array([0, 1.0, 0, 0, 0, 0, 0]))
    assert np.isclose(np.linalg.norm((jac @ out.command.joint_velocity)[3:]), 0.5)


def test_ee_twist_commands_are_resolved_and_limited():
    rng = np.random.default_rng(0)
    jac = rng.normal(size=(6, 7))
    f, clock = make(jacobian=lambda s: jac)
    out = None
    for _ in range(40):
        clock.t += PERIOD
        fresh(f, clock)
        out = f.filter(Command(ee_twist=np.array([0.1, 0, 0, 0, 0, 0])), state())
    twist = jac @ out.command.joint_velocity
    np.testing.assert_allclose(twist, [0.1, 0, 0, 0, 0, 0], atol=1e-3)


def test_require_enable():
    f, clock = make(require_enable=True)
    out = settle(f, clock, np.full(7, 0.5))
    assert "not_enabled" in out.events and not np.any(out.command.joint_velocity)
    clock.t += PERIOD
    fresh(f, clock, events=("enable",))
    assert np.any(f.filter(Command(joint_velocity=np.full(7, 0.5)), state()).command.joint_velocity)


hostile = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([1e12, -1e12, np.nan, np.inf, -np.inf, 0.0]))
vectors = st.one_of(st.lists(hostile, min_size=7, max_size=7), st.lists(hostile, min_size=0, max_size=12))
positions = st.lists(st.floats(-3.5, 3.8), min_size=7, max_size=7)


def check_within_limits(f: SafetyFilter, out: np.ndarray, q: np.ndarray, jac=None) -> None:
    assert out.shape == (7,) and np.all(np.isfinite(out))
    assert np.all(np.abs(out) <= 0.5 * PANDA_DQ + 1e-9)
    near_up = q >= PANDA_QMAX - 0.1
    near_down = q <= PANDA_QMIN + 0.1
    assert not np.any(near_up & (out > 0)) and not np.any(near_down & (out < 0))
    if jac is not None:
        tw = jac @ out
        assert np.linalg.norm(tw[:3]) <= 0.25 + 1e-6 and np.linalg.norm(tw[3:]) <= 0.5 + 1e-6


@settings(max_examples=300, deadline=None)
@given(commands=st.lists(st.tuples(vectors, positions, st.booleans(), st.booleans()), min_size=1, max_size=15),
       with_twist=st.booleans())
def test_any_command_sequence_is_finite_and_within_limits(commands, with_twist):
    jac = np.random.default_rng(1).normal(size=(6, 7)) * 0.3
    f, clock = make(jacobian=lambda s: jac)
    for values, q, fresh_input, twist in commands:
        clock.t += PERIOD
        if fresh_input:
            fresh(f, clock)
        arr = np.asarray(values, dtype=float)
        cmd = Command(ee_twist=arr) if (twist and with_twist) else Command(joint_velocity=arr)
        q = np.asarray(q)
        out = f.filter(cmd, state(q)).command.joint_velocity
        check_within_limits(f, out, q, jac)


@settings(max_examples=150, deadline=None)
@given(commands=st.lists(st.lists(st.floats(-1e12, 1e12), min_size=7, max_size=7), min_size=2, max_size=40))
def test_integrated_motion_respects_acceleration(commands):
    """On a consistent trajectory (q integrates the output), every change obeys the acceleration limit."""
    f, clock = make()
    q, prev = HOME.copy(), np.zeros(7)
    for values in commands:
        clock.t += PERIOD
        fresh(f, clock)
        out = f.filter(Command(joint_velocity=np.asarray(values)), state(q)).command.joint_velocity
        check_within_limits(f, out, q)
        assert np.all(np.abs(out - prev) <= 5.0 * PERIOD + 1e-9)
        prev, q = out, q + out * PERIOD


@pytest.mark.parametrize("jacobian", [lambda s: 1 / 0, lambda s: np.full((6, 7), np.nan), lambda s: np.ones((3, 7))])
def test_a_broken_jacobian_is_a_kinematics_fault_and_a_ramp_to_zero(jacobian):
    f, clock = make()
    settle(f, clock, [0.5] * 7, n=20)  # moving, with the end-effector rule off (no Jacobian yet)
    f.limits.jacobian = jacobian
    clock.t += PERIOD
    fresh(f, clock)
    out = f.filter(Command(joint_velocity=np.full(7, 0.5)), state())
    assert "kinematics_fault" in out.events
    step = 5.0 * PERIOD  # the acceleration rule still holds: a ramp, not a step
    assert np.allclose(out.command.joint_velocity, 0.5 - step)


def test_a_non_finite_joint_state_latches_nonfinite():
    f, clock = make()
    clock.t += PERIOD
    fresh(f, clock)
    out = f.filter(Command(joint_velocity=np.full(7, 0.1)), state(np.full(7, np.nan)))
    assert "nonfinite" in out.events and f.latched == "nonfinite" and not np.any(out.command.joint_velocity)
    clock.t += PERIOD
    fresh(f, clock)
    assert "nonfinite" in f.filter(Command(joint_velocity=np.full(7, 0.1)), state()).events  # latched until reset


def _jacobian_family(kind: int):
    """Smooth state-dependent Jacobians; kind 1 is near a singularity (two rows almost parallel), kind 2 large."""
    rng = np.random.default_rng(kind)
    base = rng.normal(size=(6, 7)) * (0.3 if kind != 2 else 1.5)
    if kind == 1:
        base[4] = base[3] + 1e-4 * rng.normal(size=7)

    def jac(st: RobotState) -> np.ndarray:
        q = np.asarray(st.q, dtype=float)
        return base + 0.2 * np.outer(np.sin(q[:6]), np.cos(q))
    return jac


@settings(max_examples=200, deadline=None)
@given(commands=st.lists(st.tuples(vectors, st.booleans(), st.sampled_from(["", "", "", "stop", "reset"])),
                         min_size=2, max_size=40),
       start=st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7), kind=st.integers(0, 2),
       twist=st.booleans())
def test_every_output_meets_every_rule_at_once(commands, start, kind, twist):
    """Random commands (NaN, inf, huge, wrong length, twists) from states near the joint limits, with a
    state-dependent Jacobian, on a trajectory where q integrates the output: every output meets the joint speed,
    end-effector speed, acceleration and position-margin rules together, and every stop is a ramp."""
    jac = _jacobian_family(kind)
    # q integrates the output here, a reset included: a robot that cannot teleport (a simulator's reset puts
    # the arm at rest at once, and the filter then starts from zero; hypothesis found that jump)
    f, clock = make(jacobian=jac, teleports=False)
    u = np.asarray(start)
    q = np.where(u > 0, PANDA_QMAX - 0.1 * u, PANDA_QMIN - 0.1 * u)  # within 0.1 rad of a limit, either side
    prev = np.zeros(7)
    for values, fresh_input, event in commands:
        clock.t += PERIOD
        if fresh_input or event:
            fresh(f, clock, events=(event,) if event else ())
        arr = np.asarray(values, dtype=float)
        cmd = Command(ee_twist=arr) if twist and arr.shape == (6,) else Command(joint_velocity=arr)
        out = f.filter(cmd, state(q)).command.joint_velocity
        check_within_limits(f, out, q, jac(state(q)))
        assert np.all(np.abs(out - prev) <= 5.0 * PERIOD + 1e-9)  # a ramp, never a step
        if f.latched:  # a stop: the fastest joint slows by a full acceleration step each period, none speeds up
            assert np.max(np.abs(out)) <= max(np.max(np.abs(prev)) - 5.0 * PERIOD, 0.0) + 1e-9
            assert np.all(np.abs(out) <= np.abs(prev) + 1e-9)
        prev, q = out, q + out * PERIOD


MISBEHAVING = textwrap.dedent('''
    """A third-party controller that does everything wrong, in turns: square waves, raises, overruns, NaN."""
    import time

    import numpy as np

    import lila_core


    class Bad(lila_core.Controller):
        def __init__(self, config):
            self.k = 0

        def act(self, state, frame, grounded):
            self.k += 1
            if self.k % 7 == 0:
                raise RuntimeError("diverged")
            if self.k % 11 == 0:
                time.sleep(0.06)  # over a 50 ms period
            if self.k == 90:
                return lila_core.Command(joint_velocity=np.full(7, np.nan))
            sign = 1.0 if (self.k // 5) % 2 else -1.0
            return lila_core.Command(joint_velocity=np.full(7, 10.0 * sign))  # a square wave, 4x the datasheet

        preview = act


    @lila_core.hookimpl
    def register_controllers(register):
        register("bad", Bad)
''')


@pytest.mark.parametrize("fast", [True, False])
def test_a_misbehaving_controller_never_gets_past_the_filter(tmp_path, fast):
    site = make_dist(tmp_path / "site", "lila-bad", "0.1.0", {"bad": "lila_bad"}, {"lila_bad": MISBEHAVING})
    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(k * 0.05, 2), "axes": [0.5, 0.0]} for k in range(120)])
    log = tmp_path / "s"
    res = run("lila-run", "--robot", "panda-bullet", "--set", "robot.scene=null", "--controller", "bad",
              "--input", "replay", "--set", f"input.path={trace}", "--duration", "5", "--headless",
              *(["--fast"] if fast else []), "--log", str(log), "--json", env={"PYTHONPATH": str(site)}, timeout=120)
    assert res.returncode == 0, res.stderr
    summary, steps = json.loads(res.stdout), read_steps(log)
    assert summary["safety_events"]["controller_fault"] >= 10 and summary["safety_events"]["nonfinite"] > 0
    speeds = np.array([s["cmd_safe"] for s in steps])
    assert np.all(np.abs(speeds) <= 0.5 * PANDA_DQ + 1e-9)
    assert np.all(np.abs(np.diff(speeds, axis=0)) <= 5.0 * PERIOD + 1e-9)
    assert not np.any(speeds[-1])  # the log ends at rest
