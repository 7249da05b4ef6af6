"""The FR3 backend against franka-sim, the simulator that speaks the robot's own network protocol (docs/franka.md).

.ci/run installs it in a virtual environment of its own and says where (``LILA_FRANKA_SIM``: its server command,
``FR3_MJCF``: the arm model); these tests start it, with --enforce-comm-constraints and --enforce-motion-limits,
for as long as they run (it costs a core while it runs). A server already listening on 127.0.0.1 is used as it
is. Skipped, with the reason, where pylibfranka or the simulator is missing."""
from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import time

import numpy as np
import pytest
from conftest import read_steps, write_trace

HOST = "127.0.0.1"
pytestmark = pytest.mark.slow
#: franka-sim's shoulder (joint 2) goes no lower than this under velocity commands, whatever the arm's limits
SHOULDER_FLOOR = -0.5
#: each stick axis drives one joint at a tenth of its speed: joint-level tests
JOINTS_SLOWLY = ("--controller", "direct", "--set", "controller.gain=0.1")
#: the end-effector speed rules at their widest, so a joint alone is held by the filter's joint-speed cap (half
#: the datasheet's) and its braking before the limits (the default 0.5 rad/s of tool rotation would hold it first)
AT_THE_JOINT_CAP = ("--set", "safety.max_ee_speed=1.0", "--set", "safety.max_ee_angular_speed=3.0")


def missed_cycles(summary: dict) -> str | None:
    """No motion the robot stopped, but for missed 1 kHz cycles: the simulator counts them, and a two-core
    machine running the suite beside it cannot always give a non-real-time process every cycle (a real FR3
    needs a real-time kernel, docs/franka.md). Returns the first such fault, for the test to skip on."""
    faults = [w for w in summary["warnings"] if "stopped the motion" in w]
    if faults and all("communication_constraints_violation" in w for w in faults):
        return f"franka-sim saw missed cycles on this loaded machine: {faults[0]}"
    assert not faults, faults
    return None


def no_aborted_motion(summary: dict) -> None:
    if (missed := missed_cycles(summary)) is not None:
        pytest.skip(missed)


def _sim_running() -> bool:
    try:
        with socket.create_connection((HOST, 1337), timeout=1.0):
            return True
    except OSError:
        return False


class Simulator:
    """The franka-sim server these tests started (``process``), or one that was already there (None)."""

    def __init__(self) -> None:
        self.process: subprocess.Popen | None = None

    def start(self) -> None:
        command = [os.environ["LILA_FRANKA_SIM"], "--enforce-comm-constraints", "--enforce-motion-limits"]
        # the robot is a machine of its own with a real-time controller; on two shared cores the simulator that
        # stands in for it runs at real-time priority where permitted (below the link's, robots/lila_franka/
        # link.py), so a busy test suite does not starve the robot's side of the protocol
        if shutil.which("chrt") and subprocess.run(["chrt", "-f", "20", "true"], capture_output=True).returncode == 0:
            command = ["chrt", "-f", "20", *command]
        self.process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        while not _sim_running():
            if self.process.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("franka-sim did not start")
            time.sleep(0.2)

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            deadline = time.monotonic() + 10
            while _sim_running() and time.monotonic() < deadline:
                time.sleep(0.1)


@pytest.fixture(scope="module")
def simulator():
    pytest.importorskip("pylibfranka", reason="pylibfranka is not installed (pip install -e '.[franka]')")
    server = Simulator()
    if not _sim_running():
        if not (os.environ.get("LILA_FRANKA_SIM") and os.environ.get("FR3_MJCF")):
            pytest.skip("no franka-sim: .ci/run installs it (LILA_FRANKA_SIM, FR3_MJCF); docs/franka.md says how")
        try:
            server.start()
        except RuntimeError as exc:
            pytest.skip(str(exc))
    yield server
    server.stop()


@pytest.fixture
def sim(simulator) -> str:
    return HOST


def test_the_kinematics_match_the_robot_s_own_model(sim):
    import pylibfranka as pf
    from lila_franka import arm

    robot = pf.Robot(sim, pf.RealtimeConfig.kIgnore)
    state = robot.read_once()
    f_t_ee = arm.column_major(state.F_T_EE)
    ours = arm.jacobian(np.asarray(state.q), f_t_ee)
    theirs = arm.column_major(robot.load_model().zero_jacobian(state))
    assert np.abs(ours - theirs).max() < 1e-6
    # and the Jacobian is the derivative of the pose the backend reports
    q, dq = np.asarray(state.q), np.array([0.3, -0.2, 0.1, 0.2, -0.1, 0.3, 0.2]) * 1e-4
    moved = arm.tool_pose(q + dq, f_t_ee)[:3, 3] - arm.tool_pose(q, f_t_ee)[:3, 3]
    assert np.allclose(moved, ours[:3] @ dq, atol=1e-8)


def test_the_1khz_stream_keeps_inside_its_acceleration_and_jerk_and_never_overshoots():
    """The link's limiter (no robot needed): 20 Hz steps of the filtered command, out, reversed, to zero."""
    from lila_franka.link import ACCEL, DT, JERK, limited

    v, a, out = np.zeros(7), np.zeros(7), []
    for target in [1.0] * 800 + [-0.5] * 800 + [0.0] * 800:
        v_new, a_new = limited(np.full(7, target), v, a, DT)
        assert np.abs(a_new).max() <= ACCEL + 1e-9 and np.abs(a_new - a).max() <= JERK * DT + 1e-9
        v, a = v_new, a_new
        out.append(v[0])
    out = np.array(out)
    assert out[:800].max() <= 1.0 + 1e-12 and out[800:1600].min() >= -0.5 - 1e-12  # no overshoot
    assert abs(out[799] - 1.0) < 1e-6 and abs(out[-1]) < 1e-9  # each target reached, at rest at the end
    assert out[1600:].max() <= 1e-12  # from -0.5 to zero without crossing it


def test_a_panda_model_is_refused_on_the_fr3_unless_forced(caplog):
    """The bundled LILA model was recorded on the Panda (its model.json's joint_range): on an arm with the FR3's
    limits it is refused with the reason, on the Panda's accepted, and with controller.force driven anyway."""
    from pathlib import Path

    from lila_franka import arm
    from lila_latent.controller import LearnedConfig, LilaController

    from lila_core import ConfigError, RobotLimits

    model = Path(__file__).resolve().parents[1] / "robots" / "lila_panda_bullet" / "models" / "lila"

    class Arm:  # only what setup reads: the joint count and the limits
        dof = 7

        def __init__(self, q_min, q_max):  # type: ignore[no-untyped-def]
            self.q_min, self.q_max = np.asarray(q_min), np.asarray(q_max)

        def limits(self) -> RobotLimits:
            return RobotLimits(self.q_min, self.q_max, arm.DQ_MAX)

    with pytest.raises(ConfigError, match=r"joint limits differ from this robot's \(joint 1: \[-2.8973, 2.8973\] "
                                          r"there, \[-2.7437, 2.7437\] here; 7 joint\(s\) differ\)"):
        LilaController(LearnedConfig(model=model)).setup(Arm(arm.Q_MIN, arm.Q_MAX))
    panda = LilaController(LearnedConfig(model=model)).model.joint_range
    LilaController(LearnedConfig(model=model)).setup(Arm(*panda))  # the arm it was recorded on
    LilaController(LearnedConfig(model=model, force=True)).setup(Arm(arm.Q_MIN, arm.Q_MAX))
    assert "driven anyway (controller.force)" in caplog.text


def test_the_generated_urdf_is_the_dh_table():
    """The end-effector baseline's placo model of the FR3 (a URDF generated from the DH table) has the tool
    where the backend's own kinematics put it (no robot needed)."""
    import tempfile

    placo = pytest.importorskip("placo")
    from lila_franka import arm

    from lila_core import kinematic_urdf

    f_t_ee = np.eye(4)
    f_t_ee[:3, 3] = [0.01, 0.0, 0.1034]  # a tool past the flange, as the Franka Hand's
    with tempfile.TemporaryDirectory() as folder:
        path = f"{folder}/fr3.urdf"
        with open(path, "w") as out:
            out.write(arm.urdf(f_t_ee))
        robot = placo.RobotWrapper("", placo.Flags.ignore_collisions, kinematic_urdf(path))
    for q in np.random.default_rng(0).uniform(arm.Q_MIN, arm.Q_MAX, (5, 7)):
        for name, value in zip(arm.JOINTS, q):
            robot.set_joint(name, float(value))
        robot.update_kinematics()
        assert np.abs(robot.get_T_world_frame(arm.TOOL) - arm.tool_pose(q, f_t_ee)).max() < 1e-8


def test_the_end_effector_baseline_drives_the_simulated_arm(cli, tmp_path, sim):
    """--robot franka's preset, end-effector control: the stick's first axis moves the tool out along x and
    back, y and z held."""
    # a reset first: the arm drives home through the filter (earlier tests left it elsewhere; franka-sim's
    # collision capsules stop the shoulder short of it, and homing gives up), then the stick
    axes = [[0.0, 0.0]] * 80 + [[0.6, 0.0]] * 30 + [[-0.6, 0.0]] * 30 + [[0.0, 0.0]] * 20
    lines = [{"t": round(i * 0.05, 2), "axes": a} for i, a in enumerate(axes)]
    lines[0]["events"] = ["reset"]
    trace = write_trace(tmp_path / "t.jsonl", lines)
    res = cli("lila-run", "--robot", "franka", "--set", f"robot.host={sim}", "--input", "replay", "--set",
              f"input.path={trace}", "--duration", "8", "--log", str(tmp_path / "s"), "--json", timeout=120)
    assert res.returncode == 0, res.stderr
    no_aborted_motion(json.loads(res.stdout))
    ee = np.array([r["ee"] for r in read_steps(tmp_path / "s")])[80:]
    out = int(np.argmax(ee[:, 0]))
    assert ee[out, 0] - ee[0, 0] > 0.07  # 0.6 x 0.15 m/s for 1.5 s, at the simulator's pace
    assert abs(ee[-1, 0] - ee[0, 0]) < 0.03 and np.abs(ee[:, 1] - ee[0, 1]).max() < 0.01
    # z held within 2 cm: franka-sim's shoulder sags under gravity by about a centimetre (docs/franka.md)
    assert np.abs(ee[:, 2] - ee[0, 2]).max() < 0.02


def test_a_replayed_session_moves_the_simulated_arm_as_commanded(cli, tmp_path, sim):
    """Joint 1 (the base, free of gravity's load) driven out and back: each leg moves it by the integral of what
    passed the safety filter, the other joints hold, the arm ends at rest, and no motion aborted."""
    axes = [[0.8, 0.0]] * 30 + [[-0.8, 0.0]] * 30 + [[0.0, 0.0]] * 20
    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(i * 0.05, 2), "axes": a} for i, a in enumerate(axes)])
    res = cli("lila-run", "--robot", "franka", "--set", f"robot.host={sim}", *JOINTS_SLOWLY, "--input", "replay",
              "--set", f"input.path={trace}", "--duration", "4", "--log", str(tmp_path / "s"), "--json", timeout=120)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["ended_by"] == "duration" and summary["final_speed"] < 0.05
    assert "stopped the motion" not in res.stderr
    steps = read_steps(tmp_path / "s")
    q = np.array([r["q"] for r in steps])
    v = np.array([r["cmd_safe"] for r in steps])
    t = np.array([r["t"] for r in steps])
    integral = np.concatenate([[np.zeros(7)], np.cumsum(v[:-1] * np.diff(t)[:, None], axis=0)])
    turn = int(np.argmax(integral[:, 0]))  # where the first leg's motion peaks
    assert integral[turn, 0] > 0.25  # the base was driven out ...
    # ... and it moved by what was commanded, then back. The arm follows the simulator's clock, which falls
    # behind real time on a loaded machine (0.9x with the suite alone on two cores, 0.6x beside other jobs):
    # the leg may come out short by that pace, never long, and the way back undoes it
    out = (q[turn] - q[0])[0] / integral[turn, 0]
    assert 0.5 < out < 1.1, out
    assert abs((q[-1] - q[0])[0] - integral[-1, 0]) < 0.15 * integral[turn, 0] + 0.03
    assert np.abs(q[:, 1:] - q[0, 1:]).max() < 0.02  # the other joints held


def test_demonstrations_recorded_on_the_arm_train_a_lila_model_that_drives_it(cli, tmp_path, sim):
    """Build item 3 end to end on the simulated FR3: a person's demonstrations with the end-effector baseline
    (`lila demos --robot franka --input ...`, three stretches between resets, the homing after each left out),
    `lila train` on them (a model for the FR3's joint range, so no --force), and a LILA session on the arm with
    it that grounds a second instruction while it moves: no motion aborted under both enforce flags, and the
    arm moves by what passed the filter."""
    lines, t = [{"t": 0.0, "axes": [0.0, 0.0], "events": ["reset"]}], 0.05
    for k, axes in enumerate([[0.5, 0.0], [0.5, 0.2], [0.5, -0.2]]):
        # homing, then 2 s: homing took 2.8-2.9 s in CI, from franka-sim's start pose and after a stretch (given
        # up by its shoulder, docs/franka.md), so each gets 5 s
        wait = 100
        for i in range(wait + 40):
            lines.append({"t": round(t, 2), "axes": axes if i >= wait else [0.0, 0.0],
                          **({"events": ["reset"]} if k and not i else {})})
            t += 0.05
    trace = write_trace(tmp_path / "demo.jsonl", lines)
    res = cli("lila", "demos", "--robot", "franka", "--set", f"robot.host={sim}", "--input", "replay", "--set",
              f"input.path={trace}", "--task", "reach-out", "--instruction", "reach out in front",
              "--duration", str(round(t, 1)), "--log", str(tmp_path / "s"), "--out", str(tmp_path / "d"),
              "--json", timeout=180)
    assert res.returncode == 0, res.stderr
    # missed cycles (a loaded machine) skip only the check of the motion, at the end: the rest runs regardless
    missed = [missed_cycles(json.loads((tmp_path / "s" / "summary.json").read_text()))]
    assert json.loads(res.stdout)["kept"] == 3 or missed[0], res.stdout  # an aborted motion: a stretch still
    assert any(r.get("auto") == "homing" for r in read_steps(tmp_path / "s"))
    res = cli("lila", "train", "--data", str(tmp_path / "d"), "--epochs", "2", "--group-size", "64",
              "--out", str(tmp_path / "m"), timeout=300)
    assert res.returncode == 0, res.stderr
    from lila_franka import arm

    model = json.loads((tmp_path / "m" / "model.json").read_text())
    assert np.allclose(model["joint_range"]["q_min"], arm.Q_MIN)  # recorded on the FR3

    lines = [{"t": round(i * 0.05, 2), "axes": [0.8, 0.0] if i < 60 else [0.0, 0.0]} for i in range(80)]
    lines[30]["instruction"] = "reach forward please"  # grounded in the background while the arm moves
    trace = write_trace(tmp_path / "go.jsonl", lines)
    res = cli("lila-run", "--robot", "franka", "--set", f"robot.host={sim}", "--controller", "lila", "--model",
              str(tmp_path / "m"), "--instruction", "reach out in front", "--input", "replay", "--set",
              f"input.path={trace}", "--duration", "4", "--log", str(tmp_path / "r"), "--json", timeout=180)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    missed.append(missed_cycles(summary))
    assert "driven anyway" not in res.stderr
    steps = read_steps(tmp_path / "r")
    assert steps[0]["accepted"] and steps[-1]["instruction"] == "reach forward please" and steps[-1]["accepted"]
    if any(missed):
        pytest.skip(next(m for m in missed if m))
    assert "robot_fault" not in summary["safety_events"], res.stderr
    q = np.array([r["q"] for r in steps])
    v = np.array([r["cmd_safe"] for r in steps])
    dt = np.diff([r["t"] for r in steps])
    commanded = np.sum(v[:-1] * dt[:, None], axis=0)
    assert np.abs(commanded).max() > 0.1  # the decoder moved the arm
    moved = q[-1] - q[0]  # by what was commanded, at the simulator's pace (0.6-1x of real time under load)
    big = np.abs(commanded) > 0.05
    if q[:, 1].min() < SHOULDER_FLOOR + 0.01:  # franka-sim holds the shoulder there (docs/franka.md)
        big[1] = False
    assert big.sum() >= 3
    assert np.all(np.sign(moved[big]) == np.sign(commanded[big]))
    assert np.all(np.abs(moved[big]) < 1.15 * np.abs(commanded[big]) + 0.02)
    assert np.all(np.abs(moved[big]) > 0.5 * np.abs(commanded[big]) - 0.02)


def test_no_host_or_a_robot_that_is_not_there_is_one_clear_line(cli, tmp_path, sim):
    trace = write_trace(tmp_path / "t.jsonl", [{"t": 0.0, "axes": [0.0, 0.0]}])
    res = cli("lila-run", "--robot", "franka", "--input", "replay", "--set", f"input.path={trace}",
              "--duration", "1", "--log", str(tmp_path / "a"))
    assert res.returncode == 2 and "robot.host: the FR3's address is required" in res.stderr
    # an address where nothing answers (TEST-NET-1): the connection times out
    res = cli("lila-run", "--robot", "franka", "--set", "robot.host=192.0.2.1", "--set", "robot.connect_timeout_s=3",
              "--input", "replay", "--set", f"input.path={trace}", "--duration", "1", "--log", str(tmp_path / "b"))
    assert res.returncode == 2 and "Traceback" not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("lila-run: error: robot.host:"), res.stderr


def test_stop_ramps_to_rest_and_bad_input_never_makes_the_robot_abort(cli, tmp_path, sim):
    """STOP while the base turns: the filter's ramp brings the command to zero within its steps and the arm to
    rest; a replay of non-finite values, a spike and a silence after that never gets a command the simulator
    (both enforce flags on) flags: no motion aborted. The session's side (its events, the ramp and the rest in
    steps.jsonl) is checked always; missed 1 kHz cycles on a loaded machine skip only the simulator's check."""
    lines = [{"t": round(i * 0.05, 2), "axes": [1.0, 0.0]} for i in range(20)]
    lines.append({"t": 1.0, "axes": [1.0, 0.0], "events": ["stop"]})
    lines += [{"t": round(1.05 + i * 0.05, 2), "axes": [1.0, 0.0]} for i in range(19)]
    lines.append({"t": 2.0, "axes": [0.0, 0.0], "events": ["reset"]})
    lines += [{"t": 2.05, "axes": [float("nan"), 0.0]}, {"t": 2.1, "axes": [0.0, 0.0], "events": ["reset"]},
              {"t": 2.15, "axes": [1e6, -1e6]}, {"t": 2.2, "axes": [-1.0, 0.0]}, {"t": 2.25, "axes": [1.0, 0.0]},
              {"t": 2.3, "axes": [-1.0, 0.0]}, {"t": 3.5, "axes": [0.0, 0.0]}]  # spikes, then 1.2 s of silence
    trace = tmp_path / "t.jsonl"
    trace.write_text("".join(json.dumps(line) + "\n" for line in lines))
    res = cli("lila-run", "--robot", "franka", "--set", f"robot.host={sim}", *JOINTS_SLOWLY, "--input", "replay",
              "--set", f"input.path={trace}", "--duration", "4.5", "--log", str(tmp_path / "s"), "--json",
              timeout=120)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    missed = missed_cycles(summary)  # a fault other than missed cycles fails here; those skip at the end
    assert {"stop", "nonfinite", "stale_input"} <= set(summary["safety_events"])
    steps = read_steps(tmp_path / "s")
    stop = next(i for i, r in enumerate(steps) if "stop" in r["events"])
    reset = next(i for i, r in enumerate(steps) if "reset" in r["events"])
    from lila_franka.link import ACCEL

    # the filter's deceleration: its own 5 rad/s^2, or what the arm reports it follows (RobotLimits.ddq_max)
    accel = min(5.0, 0.85 * ACCEL)
    speeds = np.array([np.abs(np.asarray(r["cmd_safe"])).max() for r in steps[stop - 1:reset]])
    ramp = int(np.ceil(speeds[0] / (accel * 0.05))) + 1
    # the base was turning when STOP came (unless the robot had already stopped it: a fault before STOP latched
    # the filter's own ramp, and only missed cycles get that far)
    assert speeds[0] > 0.1 or any("robot_fault" in r["safety"] for r in steps[:stop]), speeds[0]
    # a ramp, never a jump: each step's speed no higher than the last and lower by at most the deceleration's
    assert np.all(np.diff(speeds) <= 1e-9) and np.all(np.diff(speeds) >= -accel * 0.05 - 1e-9), speeds
    assert not np.any(speeds[ramp + 1:])  # zero within the ramp's steps, and while STOP holds
    q = np.array([r["q"] for r in steps[stop + ramp + 6:reset]])  # the 1 kHz ramp and the state's lag after it
    assert np.abs(np.diff(q, axis=0)).max() < 0.002  # at rest while STOP holds
    assert summary["final_speed"] < 0.05  # read as the filter's ramp ends; the 1 kHz ramp finishes after it
    if missed is not None:  # the robot's own side: it flagged no command
        pytest.skip(missed)
    assert "robot_fault" not in summary["safety_events"], res.stderr


def test_a_stale_target_brings_the_arm_to_rest_by_itself(sim):
    """The session stops sending (stalled, or gone): after the stale time the link ramps to zero on its own."""
    from lila_franka.link import ArmLink

    link = ArmLink(sim)
    try:
        link.command(np.array([0.2, 0, 0, 0, 0, 0, 0]))
        time.sleep(0.1)
        assert link.read()[2][0] > 0.1  # moving, toward the one command it was given
        time.sleep(0.6)
        assert np.abs(link.read()[2]).max() < 1e-6 and not link.error()  # at rest, nothing aborted
    finally:
        link.close()
    assert not link.process.is_alive()


def test_the_link_s_clamp_stops_a_stalled_joint_inside_the_margin_and_under_the_robot_s_speed_limits():
    """The link's 1 kHz loop alone (no robot: the position integrated from what it sends), fed by the session's
    own safety filter at 20 Hz driving a joint at its joint-speed cap toward a limit, for every joint and both
    limits: a session that goes silent once the joint is 0.2 rad from the margin (the filter's 0.91 rad/s
    there, for joints 1-4), and one that never does; and joints 1 and 2 stalled on a robot whose cycles come
    1.5 ms apart. Each joint stops inside the margin, never faster than the FR3's position-based velocity limit
    (arm.DQ_OFFSET, arm.DQ_DECEL: past it the robot aborts the motion), within the link's acceleration and jerk.
    Without the clamp the stall carries joint 1 0.29 rad, past the margin."""
    from lila_franka import arm
    from lila_franka.link import ACCEL, DT, JERK, STALE_S, limited, toward_limits

    from lila_core import Command, InputFrame, RobotLimits, RobotState
    from lila_core.safety import SafetyConfig, SafetyFilter

    margin = SafetyConfig().joint_limit_margin
    # one lane per case (joint, direction, stalled, the robot's cycle in ms, clamped)
    cases = [(j, toward, stall, 1.0, True) for stall in (True, False) for toward in (1.0, -1.0) for j in range(7)]
    cases += [(0, 1.0, True, 1.5, True), (1, -1.0, True, 1.5, True), (0, 1.0, True, 1.0, False)]
    n, lanes = len(cases), np.arange(len(cases))
    joint, toward, stalls, pace, clamped = (np.array(column) for column in zip(*cases))
    limit = np.where(toward > 0, arm.Q_MAX[joint], arm.Q_MIN[joint])
    backend = RobotLimits(arm.Q_MIN, arm.Q_MAX, arm.DQ_MAX, ddq_max=0.85 * ACCEL)  # the backend's, no Jacobian
    clocks = np.zeros(n)  # each lane's session time: its robot's cycles, pace ms each
    filters = [SafetyFilter(SafetyConfig(), backend, 0.05, lambda i=i: clocks[i], teleports=False) for i in lanes]
    q, v, a = np.tile(arm.HOME, (n, 1)), np.zeros((n, 7)), np.zeros((n, 7))
    q[lanes, joint] = limit - toward * (margin + 0.8)
    stick = np.zeros((n, 7))
    stick[lanes, joint] = toward * 10.0
    target, given, sent = np.zeros((n, 7)), np.zeros(n), np.full(n, -1)
    for k in range(3000):
        clocks[:] = k * DT * pace
        room = toward * (limit - q[lanes, joint]) - margin
        due = (clocks // 0.05 > sent) & (~stalls | (room > 0.2) | (k == 0))  # a stalled session sends no more
        for i in np.flatnonzero(due):
            filters[i].note_input(InputFrame(axes=(1.0,), t=clocks[i]))
            state = RobotState(q[i], v[i], np.zeros(7), 0.0, clocks[i])
            target[i] = filters[i].filter(Command(joint_velocity=stick[i]), state).command.joint_velocity
            given[i], sent[i] = clocks[i], clocks[i] // 0.05
        aim = np.where((clocks - given <= STALE_S)[:, None], target, 0.0)
        aim = np.where(clamped[:, None], toward_limits(aim, q, margin, pace[:, None]), aim)
        v_new, a_new = limited(aim, v, a, DT)  # one step a cycle, however long the cycle
        assert np.abs(a_new).max() <= ACCEL + 1e-9 and np.abs(a_new - a).max() <= JERK * DT + 1e-9
        v, a = v_new, a_new
        q = q + v * DT * pace[:, None]
        # the robot's limit on the speed it is sent, at the position it reports (its tolerance: 1e-3 rad/s)
        robot = np.sqrt(2.0 * arm.DQ_DECEL[joint] * np.maximum(toward * (limit - q[lanes, joint]), 0.0))
        over = toward * v[lanes, joint] - np.maximum(robot - arm.DQ_OFFSET[joint], 0.0)
        assert np.all(over[clamped] <= 1e-3), [cases[i] for i in np.flatnonzero(clamped & (over > 1e-3))]
    assert np.abs(v).max() < 1e-9  # all at rest
    past = toward * (q[lanes, joint] - limit) + margin  # how far past the margin each joint came to rest
    assert past[-1] > 0.08, past[-1]  # the case the clamp is for: 0.29 rad of travel in 0.2 rad of room
    wrong = [(cases[i], round(float(past[i]), 4)) for i in np.flatnonzero(clamped & ((past <= -0.04) | (past > 0)))]
    assert not wrong  # inside the margin, and close to it (the stall's braking; else the filter's own stop)
    at = arm.Q_MAX - 0.05  # inside the margin (the arm started there): nothing further, away at full speed
    assert np.all(toward_limits(np.ones(7), at, margin) == 0.0)
    assert np.all(toward_limits(-np.ones(7), at, margin) == -1.0)
    assert np.all(toward_limits(np.ones(7), np.full(7, np.nan), margin) == 0.0)


def test_a_session_that_stalls_driving_a_joint_at_its_cap_toward_its_limit_stops_inside_the_margin(tmp_path, sim):
    """A real session drives the base joint at the filter's joint-speed cap toward its nearer limit; when its log
    shows the joint braking in the filter's rule, under 0.25 rad from the margin, the session's process is
    frozen (SIGSTOP: no command for 0.6 s, its link still running), then let go. The link held the last target
    for its stale time, and its clamp stopped the joint inside the margin: the joint positions franka-sim
    reported, in the session's log, never pass the limit less the safety filter's margin (2 mm of tolerance),
    and no motion aborted (without the clamp franka-sim aborts it: the FR3's position-based velocity limit)."""
    import signal

    import pylibfranka as pf
    from conftest import BIN
    from lila_franka import arm

    from lila_core.safety import SafetyConfig

    margin = SafetyConfig().joint_limit_margin
    robot = pf.Robot(sim, pf.RealtimeConfig.kIgnore)
    q0 = float(robot.read_once().q[0])
    del robot  # the session's link connects next
    toward = 1.0 if q0 >= 0 else -1.0  # the nearer limit
    edge = arm.Q_MAX[0] - margin if toward > 0 else arm.Q_MIN[0] + margin
    travel = abs(edge - q0) / 1.31  # s at the filter's cap (half the datasheet's 2.62 rad/s)
    out, back = travel + 1.5, travel + 0.2  # the stall within the first leg; the second brings the joint back
    lines = [{"t": round(i * 0.05, 2), "axes": [toward if i * 0.05 < out else -toward, 0.0]}
             for i in range(int((out + back) / 0.05))]
    lines.append({"t": round(out + back + 0.3, 2), "axes": [0.0, 0.0]})
    trace = write_trace(tmp_path / "t.jsonl", lines)
    session = subprocess.Popen([str(BIN / "lila-run"), "--robot", "franka", "--set", f"robot.host={sim}",
                                "--set", "robot.gripper=false", "--controller", "direct", *AT_THE_JOINT_CAP,
                                "--input", "replay", "--set", f"input.path={trace}",
                                "--duration", str(round(out + back + 0.5, 1)), "--log", str(tmp_path / "s"),
                                "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log, stalled = tmp_path / "s" / "steps.jsonl", False
    try:
        deadline = time.monotonic() + 60
        while not stalled and session.poll() is None and time.monotonic() < deadline:
            with open(log, "rb") if log.exists() else open(os.devnull, "rb") as steps_file:
                steps_file.seek(max(0, steps_file.seek(0, os.SEEK_END) - 4096))  # its last lines
                rows = steps_file.read().decode().splitlines()
            last = json.loads(rows[-1]) if rows and rows[-1].endswith("}") else None
            if last is not None and toward * (edge - last["q"][0]) < 0.25:
                session.send_signal(signal.SIGSTOP)  # the session stalls; its link does not
                stalled = True
                time.sleep(0.6)  # the link's stale time (0.2 s), then its ramp to rest
                session.send_signal(signal.SIGCONT)
            time.sleep(0.01)
        res_out, err = session.communicate(timeout=60)
    finally:
        if session.poll() is None:
            session.send_signal(signal.SIGCONT)
            session.kill()
    assert session.returncode == 0, err
    steps = read_steps(tmp_path / "s")
    q = np.array([r["q"][0] for r in steps])
    past = float(np.max(toward * (q - edge)))  # how far past the margin the joint ever was (< 0: never)
    assert past < 0.002, past
    no_aborted_motion(json.loads(res_out))  # missed cycles (a loaded machine) stop the arm early: a skip
    assert stalled, err
    t = np.array([r["t"] for r in steps])
    gap = int(np.argmax(np.diff(t)))  # the last step before the stall
    assert t[gap + 1] - t[gap] > 0.5
    # stalled while driving hard toward the limit, where the held target would carry the joint past the margin
    before = steps[gap]
    assert toward * before["cmd_safe"][0] > 0.5 and 0.08 < toward * (edge - before["q"][0]) < 0.3, before
    assert toward * (q[-1] - q0) < 0.4  # driven back (the tests after this one need the base joint's range)


def test_a_motion_the_robot_aborted_is_recovered_on_request_and_the_arm_moves_again(sim):
    """The link paused for 100 ms (SIGSTOP: a process the machine did not run for that long) misses 100 of the
    robot's cycles: the robot aborts the motion with communication_constraints_violation, the link latches its
    text and holds; a recovery request clears it and the next command moves the arm."""
    import signal

    from lila_franka.link import ArmLink

    link = ArmLink(sim)
    try:
        link.command(np.array([0.1, 0, 0, 0, 0, 0, 0]))
        time.sleep(0.3)
        os.kill(link.process.pid, signal.SIGSTOP)
        time.sleep(0.1)
        os.kill(link.process.pid, signal.SIGCONT)
        deadline = time.monotonic() + 5
        while not link.error() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "communication_constraints_violation" in link.error() and link.faults() == 1
        link.recover()
        deadline = time.monotonic() + 5
        while link.error() and time.monotonic() < deadline:
            time.sleep(0.02)
        assert not link.error(), link.error()
        q0 = link.read()[0][0]
        for _ in range(10):
            link.command(np.array([0.1, 0, 0, 0, 0, 0, 0]))
            time.sleep(0.05)
        assert link.read()[0][0] - q0 > 0.02 and link.faults() == 1
    finally:
        link.close()
    assert not link.process.is_alive()


def test_a_link_whose_session_died_brings_the_arm_to_rest_and_ends(tmp_path, sim):
    """The session's process killed outright (no close, no ramp): its 1 kHz link sees itself orphaned, ramps
    the arm to rest and ends; the robot is free for the next session."""
    import signal
    import sys

    script = tmp_path / "session.py"
    script.write_text(  # the link is a spawned process: it imports this script again, so the guard
        "import time\nimport numpy as np\nfrom lila_franka.link import ArmLink\n"
        "if __name__ == '__main__':\n"
        f"    link = ArmLink({sim!r})\n    print(link.process.pid, flush=True)\n"
        "    while True:\n        link.command(np.array([0.3, 0, 0, 0, 0, 0, 0]))\n        time.sleep(0.05)\n")
    session = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        link_pid = int(session.stdout.readline())
        time.sleep(1.0)  # moving
        session.send_signal(signal.SIGKILL)
        session.wait(timeout=10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            try:
                os.kill(link_pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail("the orphaned link process is still running")
    finally:
        session.kill()
    import pylibfranka as pf

    robot = pf.Robot(sim, pf.RealtimeConfig.kIgnore)  # free again, and the arm at rest
    assert np.abs(np.asarray(robot.read_once().dq)).max() < 0.01


def test_the_hand_closes_as_a_grasp_and_opens(sim):
    from lila_franka.gripper import OPEN_WIDTH, Hand

    hand = Hand(sim, force=20.0)
    try:
        def settles(check) -> bool:  # type: ignore[no-untyped-def]
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline:
                if check(hand.width.value):
                    return True
                time.sleep(0.1)
            return False

        hand.set(True)
        assert settles(lambda w: w < 0.01), hand.width.value  # nothing between the fingers: they meet
        hand.close()
        hand = Hand(sim, force=20.0)  # a new session finds the hand closed (on what it holds) ...
        hand.set(False)  # ... and its first step, the gripper open as every session starts, leaves it so
        time.sleep(1.5)
        assert hand.width.value < 0.01
        hand.set(True)
        hand.set(False)  # the person's gripper key: open
        assert settles(lambda w: w > OPEN_WIDTH - 0.005), hand.width.value
        assert not hand.error.value
    finally:
        hand.close()


def test_ctrl_c_ends_the_session_at_rest_not_the_robot_s_connection(tmp_path, sim):
    """Ctrl-C reaches every process of the terminal's group: the link and the hand ignore it, the session ramps
    the arm to rest and closes them."""
    import signal

    from conftest import BIN

    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(i * 0.05, 2), "axes": [0.5, 0.0]} for i in range(200)])
    proc = subprocess.Popen([str(BIN / "lila-run"), "--robot", "franka", "--set", f"robot.host={sim}",
                             *JOINTS_SLOWLY, "--input", "replay", "--set", f"input.path={trace}", "--duration", "20",
                             "--log",
                             str(tmp_path / "s"), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    deadline = time.monotonic() + 60
    while not (tmp_path / "s" / "steps.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.5)
    os.killpg(proc.pid, signal.SIGINT)  # as the terminal's Ctrl-C does: the whole process group
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err  # interrupted, as shells count it (docs/getting-started.md)
    summary = json.loads(out)
    assert summary["ended_by"] == "interrupted" and "connection to the FR3 is lost" not in err
    assert summary["final_speed"] < 0.05 and "KeyboardInterrupt" not in err


def test_losing_the_robot_mid_session_ends_it_with_a_clear_error_and_a_complete_log(tmp_path, simulator):
    """The simulator killed while the arm moves; it is started again for the tests after this one."""
    import signal

    from conftest import BIN

    if simulator.process is None:
        pytest.skip("only with a franka-sim these tests started themselves (they kill it and start it again)")
    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(i * 0.05, 2), "axes": [0.4, 0.0]} for i in range(400)])
    session = subprocess.Popen([str(BIN / "lila-run"), "--robot", "franka", "--set", f"robot.host={HOST}",
                                *JOINTS_SLOWLY, "--input", "replay", "--set", f"input.path={trace}", "--duration",
                                "20", "--log", str(tmp_path / "s"), "--json"], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while not (tmp_path / "s" / "steps.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    simulator.process.send_signal(signal.SIGKILL)  # the robot is gone
    try:
        _, err = session.communicate(timeout=60)
        simulator.stop()
        # and with nothing there now, a new session is refused its connection: one clear line, exit 2
        refused = subprocess.run([str(BIN / "lila-run"), "--robot", "franka", "--set", f"robot.host={HOST}",
                                  "--input", "replay", "--set", f"input.path={trace}", "--duration", "1", "--log",
                                  str(tmp_path / "r")], capture_output=True, text=True, timeout=60)
    finally:
        simulator.stop()
        simulator.start()
    said = [line for line in refused.stderr.splitlines() if line.strip()]
    assert refused.returncode == 2 and len(said) == 1 and said[0].startswith("lila-run: error: robot.host:"), said
    assert not (tmp_path / "r").exists()
    assert session.returncode == 1, err
    assert "the connection to the FR3 is lost" in err and "Traceback" not in err
    steps = read_steps(tmp_path / "s")
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert summary["ended_by"] == "error" and summary["steps"] == len([r for r in steps if not r.get("ramp")])
    assert len(steps) > 30  # the log holds the session up to its last step


def test_a_page_s_reset_never_recovers_the_fr3(tmp_path, sim):
    """A motion the FR3 aborted (100 missed cycles: the link paused) stays latched through a display's resets:
    libfranka's recovery is not run and the arm is not driven home, and the step says what to press. The input
    device's own reset recovers it, and the arm is driven home through the filter."""
    import signal

    from lila_direct.controller import DirectConfig, DirectController
    from lila_franka.config import FrankaConfig
    from lila_franka.robot import FrankaRobot

    from lila_core import InputDevice, InputFrame
    from lila_core.loop import RESET_AT_THE_ARM, RESET_ONLY_STOP, ControlLoop, LoopOptions
    from lila_core.session import SessionLog

    class Person(InputDevice):
        """Pushes the base joint, then holds still; presses its own reset at read 60."""

        def __init__(self) -> None:
            self.reads = 0

        def read(self):  # type: ignore[no-untyped-def]
            self.reads += 1
            return InputFrame(axes=(1.0 if self.reads <= 10 else 0.0, 0.0),
                              events=frozenset({"reset"}) if self.reads == 60 else frozenset())

    robot = FrankaRobot(FrankaConfig(host=sim, gripper=False))
    recovered: list[int] = []
    original = robot.recover
    robot.recover = lambda: recovered.append(steps[0]) or original()  # type: ignore[method-assign]
    steps = [0]
    lp = ControlLoop(robot, Person(), DirectController(DirectConfig(gain=0.1)),
                     LoopOptions(control_hz=20, steps=110), session_log=SessionLog(tmp_path))

    def at_the_arm(now):  # type: ignore[no-untyped-def]
        steps[0] += 1
        if steps[0] == 12:  # the link not run for 100 ms: the robot aborts the motion
            os.kill(robot.link.process.pid, signal.SIGSTOP)
            time.sleep(0.1)
            os.kill(robot.link.process.pid, signal.SIGCONT)
        if steps[0] in (30, 40):
            lp.post_event("reset")  # the page's Reset button
    lp.observers.append(at_the_arm)
    try:
        lp.run()
        faulted = robot.link.error()
    finally:
        robot.close()
    records = read_steps(tmp_path)
    assert [i for i, r in enumerate(records) if r.get("notice") == RESET_AT_THE_ARM + RESET_ONLY_STOP] == [30, 40]
    assert all("robot_fault" in r["safety"] for r in records[25:59])  # still latched after the page's resets
    assert recovered == [59] and not faulted  # once, on the device's own reset, and it took
    assert records[59]["reset"].startswith("reset: the arm goes home")
    assert any(r.get("auto") == "homing" and np.any(r["cmd_safe"]) for r in records[60:])  # driven home
    assert "robot_fault" not in records[-1]["safety"]
