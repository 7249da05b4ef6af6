"""The 1 kHz side of the FR3: a process of its own that holds libfranka's connection and its real-time loop.

The session runs at 20 Hz in Python, beside a decoder, a grounding and displays that hold the interpreter for
milliseconds at a time; the robot needs a command every millisecond and aborts a motion after 20 missed ones.
A thread in the session's process shares its interpreter lock: measured against franka-sim with the session's
thread busy in Python, a thread got 1,419 cycles in 3 s (longest gap 16 ms, 78 % of commands delivered), a
process 2,600 with none lost (docs/franka.md). So the loop runs in a process: it reads the robot's state each
cycle and publishes it, and moves the velocity it commands toward the session's latest target within the
acceleration and jerk limits below, so the 20 Hz steps reach the arm as a smooth 1 kHz stream.

The session's filter brakes before the joint limits assuming a fresh command every 50 ms; the link holds a
target for ``STALE_S`` before it ramps down, so a session stalled at the filter's speed near a limit would carry
the joint past the margin (0.2 rad of room at 0.91 rad/s travels 0.29 rad) and into the robot's own
position-based velocity limit (an aborted motion). So every cycle the link caps each joint's speed toward its
limits from the position it just read (``toward_limits``): the speed from which its own braking stops the joint
at the limit less the margin, and below the robot's limit.

Shared with the session (``multiprocessing`` arrays under one lock): the target (7) and when it was given, the
state (q, dq, the command actually sent), a stop flag (ramp to rest and end the motion), a
recover request, and the robot's own error text once a motion aborted (a reflex, a limit, a lost connection).
A target older than ``STALE_S`` counts as zero, so an arm whose session stalls or dies ramps to rest by itself.
"""
from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time

import numpy as np

from .arm import DQ_DECEL, DQ_OFFSET, Q_MAX, Q_MIN, column_major

#: what the 1 kHz loop lets the command do per second: a share of the FR3's datasheet acceleration and jerk
#: (10 rad/s^2, 5000 rad/s^3), so that no command the session sends can reach the robot's own limits
ACCEL = 4.0
JERK = 400.0
#: the robot's cycle
DT = 0.001
#: a target older than this (the session stalled, or died) is zero: the arm ramps to rest on its own
STALE_S = 0.2
ERROR_BYTES = 600
#: the limit clamp (``toward_limits``): the time its jerk limit takes to turn a full acceleration toward a
#: limit into full braking (2 ACCEL / JERK, 20 ms), and how far the arm runs on past its commands when it brakes,
#: as time at its speed (franka-sim's joint 1 came to rest 9 mm past their integral, braking from 1 rad/s)
BRAKE_LAG_S = 2.0 * ACCEL / JERK
TRACKING_S = 0.01
#: how far under the robot's position-based velocity limit the clamp keeps (rad/s): the limiter's lag in
#: following it (DQ_DECEL^2 / 2 JERK + DQ_DECEL * DT, under 0.02), with room
ROBOT_SLACK = 0.05
#: the time over which the link averages the robot's cycle (s), and how fast the clamp's ``pace`` comes down
#: from the slowest average (per s): a machine that gets slower while the arm brakes lengthens the braking
PACE_S = 0.05
PACE_DECAY = 0.5


def toward_limits(aim: np.ndarray, q: np.ndarray, margin: float, pace: float | np.ndarray = 1.0) -> np.ndarray:
    """``aim`` with each joint's speed toward either limit capped from its position ``q``, so that braking at
    ACCEL (after BRAKE_LAG_S + TRACKING_S at that speed) stops it ``margin`` short of the limit, and kept
    ROBOT_SLACK under the FR3's own position-based velocity limit (arm.DQ_OFFSET, arm.DQ_DECEL: the lower of
    the two for the shoulder, joint 2, at speed). Away from a limit it is free; with no room (or a position
    that is not finite) nothing moves toward it. On time, the filter's commands stay below the braking cap (it
    plans with 0.85 ACCEL and a 50 ms step): the cap binds when the session's commands stop coming.

    ``pace``: the robot's cycles in milliseconds (1 on time). The link changes its command once a cycle, and
    the arm moves on it for as long as the cycle lasts, so with cycles late (missed ones; a simulator whose
    physics outruns its stream on a loaded machine) the same braking covers ``pace`` times the distance: the
    cap plans with ACCEL / pace and a jerk lag ``pace`` times as long."""
    pace = np.maximum(pace, 1.0)
    brake, lag = ACCEL / pace, BRAKE_LAG_S * pace + TRACKING_S

    def cap(room: np.ndarray) -> np.ndarray:  # room to the limit itself
        r = np.where(np.isfinite(room), np.maximum(room, 0.0), 0.0)
        stop = brake * (np.sqrt(lag ** 2 + 2.0 * np.maximum(r - margin, 0.0) / brake) - lag)
        robot = np.sqrt(2.0 * DQ_DECEL * r) - DQ_OFFSET - ROBOT_SLACK
        return np.maximum(np.minimum(stop, robot), 0.0)

    return np.clip(aim, -cap(q - Q_MIN), cap(Q_MAX - q))


def limited(target: np.ndarray, v: np.ndarray, a: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The next command toward ``target`` from velocity ``v`` and acceleration ``a``, per joint: the acceleration
    that would still let braking at JERK arrive exactly at the target (a*dt + a|a|/(2 JERK) = gap), moved by at
    most JERK*dt from the last and held within ACCEL."""
    gap = target - v
    brake = JERK * (np.sqrt(dt * dt + 2.0 * np.abs(gap) / JERK) - dt)  # |a| that closes |gap| braking at JERK
    want = np.sign(gap) * np.minimum(ACCEL, brake)
    a_new = np.clip(want, a - JERK * dt, a + JERK * dt)
    return v + a_new * dt, a_new


class Shared:
    """The arrays both processes see (created by the session, handed to the link process). The link never waits
    for their lock: a session holding it (or stalled while holding it) costs the link one cycle's fresh target,
    never a cycle."""

    def __init__(self, ctx) -> None:  # type: ignore[no-untyped-def]
        self.lock = ctx.Lock()
        self.target = ctx.Array("d", 7, lock=False)
        self.q = ctx.Array("d", 7, lock=False)
        self.dq = ctx.Array("d", 7, lock=False)
        self.sent = ctx.Array("d", 7, lock=False)
        self.f_t_ee = ctx.Array("d", 16, lock=False)  # the arm's own tool frame past the flange (column-major)
        #: the target's time (monotonic s), faults so far, the fault a recovery was asked for, 1 when the link
        #: got real-time priority
        self.values = ctx.Array("d", 4, lock=False)
        self.error = ctx.Array("c", ERROR_BYTES, lock=False)
        self.ready = ctx.Event()
        self.stop = ctx.Event()  # ramp to rest, finish the motion and disconnect


def _publish(shared: Shared, state, sent: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    q, dq, v = list(state.q), list(state.dq), sent.tolist()
    if shared.lock.acquire(False):  # busy: the session reads the previous state, a millisecond old
        try:
            shared.q[:], shared.dq[:], shared.sent[:] = q, dq, v
        finally:
            shared.lock.release()


def _fail(shared: Shared, text: str, fault: bool = True) -> None:
    with shared.lock:
        shared.error.value = text.encode("utf-8", "replace")[: ERROR_BYTES - 1]
        if fault:
            shared.values[1] += 1


def _realtime_priority() -> bool:
    """Real-time (FIFO) scheduling for this process where the system allows it (root, or an rtprio limit), as
    libfranka sets for itself when it enforces a real-time kernel: then the session, a simulator or a build
    beside the link wait for its cycle, not the other way round. Safe to ask: the loop blocks on the robot's
    state every millisecond, so it never holds a core."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(os.sched_get_priority_max(os.SCHED_FIFO) // 2))
        return True
    except (OSError, AttributeError):  # not permitted here, or not Linux: the ordinary scheduler
        return False


def run(host: str, enforce_realtime: bool, stale_s: float, shared: Shared, margin: float) -> None:
    """The link process: connect, publish the state, and run joint-velocity motions until told to stop, the
    robot is lost, or the session's process is gone; no joint driven closer than ``margin`` to its limits."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the session's to handle: it ramps and closes us
    try:
        import pylibfranka as pf

        config = pf.RealtimeConfig.kEnforce if enforce_realtime else pf.RealtimeConfig.kIgnore
        robot = pf.Robot(host, config)
        state = robot.read_once()
        shared.f_t_ee[:] = list(state.F_T_EE)
    except Exception as exc:  # the session reports it, with the robot library's own words
        _fail(shared, f"cannot connect to the FR3 at {host}: {type(exc).__name__}: {exc}", fault=False)
        shared.ready.set()
        return
    # libfranka raises its own priority when it enforces a real-time kernel; elsewhere the link asks for it
    shared.values[3] = 1.0 if enforce_realtime else float(_realtime_priority())
    parent = os.getppid()
    _publish(shared, state, np.zeros(7))
    shared.ready.set()
    fatal = (pf.NetworkException, pf.RealtimeException)  # the robot is gone, or cannot be run here at all
    while not shared.stop.is_set() and os.getppid() == parent:
        if shared.error.value:  # a motion aborted: hold until the person's reset asks to recover this fault
            with shared.lock:
                asked = shared.values[2] == shared.values[1]
            if not asked:  # meanwhile the arm's state, read as it is held: and a robot that is gone is noticed
                try:
                    _publish(shared, robot.read_once(), np.zeros(7))
                except fatal as exc:
                    _fail(shared, f"{type(exc).__name__}: {exc}")
                    return
                except Exception:
                    pass
                time.sleep(0.05)
                continue
            try:
                robot.automatic_error_recovery()
                _fail(shared, "", fault=False)
            except fatal as exc:
                _fail(shared, f"{type(exc).__name__}: {exc}")
                return
            except Exception as exc:
                _fail(shared, f"recovery failed: {exc}")
            continue
        v, a, target, given = np.zeros(7), np.zeros(7), np.zeros(7), 0.0
        control, cycle, pace, last = None, 1.0, 1.0, None
        try:
            control = robot.start_joint_velocity_control(pf.ControllerMode.JointImpedance)
            while True:
                state, _ = control.readOnce()
                now = time.monotonic()
                if last is not None:  # the robot's cycle, averaged: what one command's step lasts on the arm
                    cycle += (min(now - last, 0.02) / DT - cycle) * DT / PACE_S
                    pace = max(cycle, pace - PACE_DECAY * DT)
                last = now
                if shared.lock.acquire(False):  # busy: this cycle keeps the last target it read
                    try:
                        target, given = np.array(shared.target[:]), shared.values[0]
                    finally:
                        shared.lock.release()
                orphaned = os.getppid() != parent
                stopping = shared.stop.is_set() or orphaned  # the session is gone: come to rest, then end
                aim = target
                if stopping or now - given > stale_s or not np.all(np.isfinite(target)):
                    aim = np.zeros(7)
                # braking before the limits from the position the robot reports now, whatever the target's age
                aim = toward_limits(aim, np.asarray(state.q), margin, pace)
                # one command's step is one cycle's, even after cycles were missed (a period of 2 ms or more):
                # the robot checks each command against the last one it got, as if 1 ms apart, so a step sized
                # to the period it waited breaks its acceleration and jerk limits (franka-sim's
                # joint_motion_generator_acceleration_discontinuity, seen on a loaded machine)
                v, a = limited(aim, v, a, DT)
                done = stopping and np.abs(v).max() < 1e-6 and np.abs(a).max() < 1e-3  # at rest: finish
                if done:
                    v, a = np.zeros(7), np.zeros(7)
                command = pf.JointVelocities(v.tolist())
                if done:
                    command.motion_finished = True
                control.writeOnce(command)
                _publish(shared, state, v)
                if done:
                    break
        except fatal as exc:  # this process ends, and the session with it
            _fail(shared, f"{type(exc).__name__}: {exc}")
            return
        except Exception as exc:  # a reflex, a limit: the robot's own text, latched until a recovery
            _fail(shared, f"{type(exc).__name__}: {exc}")
            # the aborted motion's handle holds libfranka's control lock while it lives: without its release
            # every later read and the recovery fail ("another control or read operation is running")
            control = None
            try:
                _publish(shared, robot.read_once(), np.zeros(7))
            except Exception:
                pass
    try:
        del robot  # closes the connection
    except Exception:
        pass


class ArmLink:
    """The session's handle on the link process."""

    def __init__(self, host: str, enforce_realtime: bool = False, connect_timeout_s: float = 10.0,
                 control_hz: float = 20.0, margin: float | None = None):
        """``margin``: how close to its limits the link lets a joint go (rad); by default the safety filter's
        default ``joint_limit_margin``, since the backend is built without the session's safety settings."""
        if margin is None:
            from lila_core.safety import SafetyConfig

            margin = float(SafetyConfig.model_fields["joint_limit_margin"].default)
        ctx = mp.get_context("spawn")  # a fresh interpreter: nothing of the session's threads or locks
        self.shared = Shared(ctx)
        stale_s = max(STALE_S, 3.0 / control_hz)  # three of the session's periods at the least
        self.process = ctx.Process(target=run, args=(host, enforce_realtime, stale_s, self.shared, margin),
                                   daemon=True, name="lila-franka-1kHz")
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # the child starts with Ctrl-C ignored
        try:
            self.process.start()
        finally:
            signal.signal(signal.SIGINT, previous)
        try:
            deadline = time.monotonic() + connect_timeout_s
            while not self.shared.ready.wait(0.05):
                if not self.process.is_alive():
                    raise ConnectionError(f"the link to the FR3 at {host} ended before it connected")
                if time.monotonic() > deadline:
                    raise TimeoutError(f"no answer from an FR3 at {host} within {connect_timeout_s:g} s")
            if self.error():
                raise ConnectionError(self.error())
        except BaseException:
            self.close()
            raise

    def error(self) -> str:
        """The robot's latched error text ('' when none), or why the link process is gone."""
        with self.shared.lock:
            text = self.shared.error.value.decode("utf-8", "replace")
        if not text and not self.process.is_alive():
            return "the connection to the robot ended (its process exited)"
        return text

    def realtime(self) -> bool:
        """Whether the 1 kHz loop runs at real-time priority (libfranka's own, or the one it was granted)."""
        with self.shared.lock:
            return self.shared.values[3] == 1.0

    def faults(self) -> int:
        """How many motions the robot has aborted so far."""
        with self.shared.lock:
            return int(self.shared.values[1])

    def tool_frame(self) -> np.ndarray:
        """The arm's own F_T_EE (the tool past the flange), as it reported it at connection."""
        with self.shared.lock:
            values = list(self.shared.f_t_ee[:])
        T = column_major(values)
        return T if abs(T[3, 3] - 1.0) < 1e-9 else np.eye(4)

    def command(self, velocity: np.ndarray) -> None:
        """The velocity the arm should approach; it holds for a few periods, then the link brings the arm to
        rest by itself."""
        values = [float(x) for x in velocity]
        with self.shared.lock:
            self.shared.target[:] = values
            self.shared.values[0] = time.monotonic()

    def read(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q, dq, the velocity last sent)."""
        with self.shared.lock:
            q, dq, sent = self.shared.q[:], self.shared.dq[:], self.shared.sent[:]
        return np.array(q), np.array(dq), np.array(sent)

    def recover(self) -> None:
        """Ask for the robot's error recovery of the fault latched now (never of a later one)."""
        with self.shared.lock:
            self.shared.values[2] = self.shared.values[1]

    def close(self, timeout_s: float = 3.0) -> None:
        """Ramp to rest (within the limits above), finish the motion and disconnect."""
        self.command(np.zeros(7))
        self.shared.stop.set()
        self.process.join(timeout_s)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(1.0)
