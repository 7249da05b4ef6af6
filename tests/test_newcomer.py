"""A newcomer's session at a terminal: the device is checked before anything is asked, a reset says what it did,
the end of a session says why it ended (run as a person runs it: lila-run on a pseudo-terminal)."""
from __future__ import annotations

import io
import json
import os
import re
import select
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import BIN, read_steps, run, write_trace
from lila_latent.controller import LearnedConfig, LilaController
from lila_sbert.grounding import SbertConfig, SbertGrounding

from lila_core import InputDevice, InputFrame
from lila_core.assemble import robot_and_scene
from lila_core.display import EMPTY_WIDTH, NO_MODES
from lila_core.loop import ControlLoop, LoopOptions
from lila_core.plugins import PluginManager
from lila_core.session import MemoryLog

BUNDLED = Path(__file__).resolve().parents[1] / "robots" / "lila_panda_bullet" / "models"


def at_terminal(args: list[str], keys: list[tuple[float | str, bytes]] = (),
                timeout: float = 90.0) -> tuple[int, str]:
    """Run ``lila-run ARGS`` with a pseudo-terminal as its stdin and stderr (as a person's shell gives it), type
    ``keys`` (bytes, each once its time has come: seconds after the start, or once the terminal shows a text) and
    return (exit status, everything it wrote to the terminal)."""
    master, slave = os.openpty()
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}  # no display, as on a server or over SSH
    env.update(HF_HUB_OFFLINE="1", MPLBACKEND="Agg")
    proc = subprocess.Popen([str(BIN / "lila-run"), *args], stdin=slave, stderr=slave, stdout=subprocess.DEVNULL,
                            env=env, close_fds=True)
    os.close(slave)
    out, started, pending = b"", time.monotonic(), list(keys)
    try:
        while True:
            now = time.monotonic() - started
            while pending and (pending[0][0] in out.decode(errors="replace") if isinstance(pending[0][0], str)
                               else pending[0][0] <= now):
                os.write(master, pending.pop(0)[1])
            ready, _, _ = select.select([master], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the child closed the terminal
                    chunk = b""
                if not chunk and proc.poll() is not None:
                    break
                out += chunk
            elif proc.poll() is not None:
                break
            if now > timeout:
                proc.kill()
                raise AssertionError(f"lila-run did not end in {timeout} s; it wrote:\n{out.decode(errors='replace')}")
    finally:
        os.close(master)
    return proc.wait(), out.decode(errors="replace")


def test_a_missing_joystick_is_said_before_the_instruction_is_asked(tmp_path):
    status, said = at_terminal(["--robot", "panda-bullet", "--input", "joystick", "--set",
                                f"input.device={tmp_path / 'js9'}", "--log", str(tmp_path / "s")])
    assert status == 1, said
    assert "not found" in said and "--input keyboard" in said
    assert "What should the arm do" not in said  # nothing asked of a person whose device is missing
    assert not (tmp_path / "s").exists()  # a session that never started leaves no folder


class Stick(InputDevice):
    """A person's stick: pushed right throughout, a reset at step ``reset_at``."""

    def __init__(self, reset_at: int):
        self.reset_at, self.step = reset_at, 0

    def read(self) -> InputFrame:
        self.step += 1
        return InputFrame(axes=(1.0, 0.0), events=frozenset({"reset"}) if self.step == self.reset_at else frozenset())


class Knocks:
    """An observer that knocks the banana off the table at one step, as a clumsy approach would."""

    def __init__(self, scene, at: int):  # type: ignore[no-untyped-def]
        self.scene, self.at, self.steps = scene, at, 0

    def __call__(self, now: float) -> None:
        self.steps += 1
        if self.steps == self.at:
            self.scene.sim.resetBasePositionAndOrientation(self.scene.bodies["banana"], [0.2, 0.5, 0.02], [0, 0, 0, 1])


class Snapshot:
    """An observer that notes where the objects are at one step."""

    def __init__(self, scene, at: int):  # type: ignore[no-untyped-def]
        self.scene, self.at, self.steps, self.positions = scene, at, 0, {}

    def __call__(self, now: float) -> None:
        self.steps += 1
        if self.steps == self.at:
            self.positions = {name: self.scene.position(name) for name in ("banana", "basket", "bowl")}


@pytest.mark.slow
def test_a_reset_puts_the_objects_back_and_keeps_the_instruction_it_says():
    registry = PluginManager().registry
    robot, scene, hz = robot_and_scene(registry, "breakfast", None)
    try:
        controller = LilaController(LearnedConfig(model=BUNDLED / "lila"))
        grounding = SbertGrounding(SbertConfig(bank=BUNDLED / "lila"))
        memory = MemoryLog()
        # no seed given, as in a person's session: the layout drawn at the start is the one a reset lays out again
        options = LoopOptions(control_hz=hz, fast=True, steps=60, instruction="put the banana in the basket")
        loop = ControlLoop(robot, Stick(reset_at=30), controller, options, scene=scene, grounding=grounding,
                           session_log=memory)
        start, back = Snapshot(scene, at=1), Snapshot(scene, at=34)  # the layout, and a moment after the reset
        loop.observers += [start, Knocks(scene, at=10), back]  # (before the stick's arm can reach anything again)
        summary = loop.run()
    finally:
        robot.close()
    steps = memory.steps
    reset = next(s for s in steps if "reset" in s["events"])
    assert reset["reset"] == ("reset: the arm is home, the objects are back where they started; "
                              "still: 'put the banana in the basket' (a new instruction changes it)")
    for name in start.positions:  # the banana knocked away and put back, the rest where the session laid them out
        assert np.allclose(back.positions[name], start.positions[name], atol=0.01), (name, summary["seed"])
    assert isinstance(summary["seed"], int)  # the layout's seed, drawn for the session and reported
    after = [s for s in steps if s["t"] > reset["t"] + 0.2]
    assert all(s["accepted"] and s["task"] == "pick-banana" for s in after)  # the instruction shown is the one used
    assert max(np.abs(s["cmd_safe"]).max() for s in after) > 0.05  # and the arm follows the stick after a reset
    assert sum("reset" in s for s in steps) == 1


def test_the_page_is_told_when_the_language_model_is_ready():
    """Loading, then ready: the newest notice is what a page that opens later shows (tests/test_web.py)."""
    from lila_core.runner import _warm_up

    class Hub:
        notices: list[str] = []

        def notify(self, message: str) -> None:
            self.notices.append(message)

    hub = Hub()
    _warm_up(SbertGrounding(SbertConfig(bank=BUNDLED / "lila")), hub)
    assert hub.notices[0].startswith("loading the language model")
    assert hub.notices[-1] == "the language model is ready: say what the arm should do"


@pytest.mark.slow
def test_what_is_typed_at_the_keyboard_stays_on_the_terminal_line(tmp_path):
    """The session hands the keyboard the status line's shared line: while an instruction is typed, the status
    line redraws what is typed (every redraw), never its status over it."""
    typed = "instruction> put the ban  (Enter sends, Esc cancels)"
    status, said = at_terminal(["--robot", "panda-bullet", "--input", "keyboard", "--ui", "none", "--duration", "3",
                                "--log", str(tmp_path / "a")],
                               # Enter at the instruction prompt (asked after the banner): start without one;
                               # then, once the session runs, the keyboard's i and an instruction half typed
                               keys=[("i type an instruction", b"\n"), ("no instruction yet", b"iput the ban")])
    assert status == 0, said
    # the keyboard writes it once as the keys arrive; the status line, redrawing every 0.25 s, writes it again
    assert said.count(typed) >= 3, said
    assert "no instruction yet" not in said.split(typed, 1)[1].split("session over", 1)[0], said


@pytest.mark.slow
def test_the_keyboard_on_a_windowless_panda_opens_the_page_and_says_how_it_ended(tmp_path):
    args = ["--robot", "panda-bullet", "--input", "keyboard"]
    status, said = at_terminal([*args, "--duration", "2", "--log", str(tmp_path / "a")],
                               keys=[(0.0, b"\n")])  # Enter at the prompt, if one were asked: none is
    assert status == 0, said
    assert "no window shows the arm here: the operator's page does" in said
    assert re.search(r"operator page: http://127\.0\.0\.1:\d+/\?token=", said)  # on a free port
    assert "What should the arm do" not in said  # the page (or the keyboard's i) takes the instruction
    assert f"({NO_MODES})" in said  # LILA: the banner's m does nothing
    assert "session over (its time is up)" in said and "stopped (STOP)" not in said
    assert (tmp_path / "a" / "summary.json").is_file()

    # the terminal's output logged as well (``lila-run ... 2>&1 | tee log``): the person is still at the keyboard
    master, slave = os.openpty()
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    logged = subprocess.run([str(BIN / "lila-run"), *args, "--duration", "2", "--log", str(tmp_path / "c")],
                            stdin=slave, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env,
                            timeout=90)
    os.close(slave)
    os.close(master)
    assert logged.returncode == 0, logged.stderr
    assert re.search(r"operator page: http://127\.0\.0\.1:\d+/", logged.stderr), logged.stderr

    status, said = at_terminal([*args, "--ui", "none", "--instruction", "put the banana in the basket",
                                "--duration", "1", "--log", str(tmp_path / "b")])
    assert status == 0, said
    assert "operator page" not in said and "add --ui web to see it" in said
    assert "no instruction yet" not in said and "put the banana in the basket' 1.00" in said  # the status line

    # the page chosen by name (a port of one's choice, over SSH): the terminal keeps its status line beside it
    status, said = at_terminal([*args, "--ui", "web", "--duration", "2", "--log", str(tmp_path / "d")])
    assert status == 0, said
    assert "operator page: http://" in said and "no instruction yet" in said, said


def test_the_trajectory_picture_marks_the_objects_and_the_target(tmp_path):
    from PIL import Image

    from lila_core.pictures import trajectory

    ee = np.array([[0.3, 0.0, 0.5], [0.5, 0.2, 0.2], [0.55, 0.3, 0.1]])
    objects = {"banana": (0.6, 0.1, 0.0), "basket": (0.42, 0.3, 0.0), "bowl": (0.36, -0.14, 0.0)}

    def pixels(**marks) -> int:  # of the target's amber
        trajectory(tmp_path / "t.png", ee, **marks)
        image = np.asarray(Image.open(tmp_path / "t.png").convert("RGB")).astype(int)
        return int(np.sum(np.abs(image - (255, 176, 0)).sum(axis=2) < 40))

    assert pixels(objects=objects) == 0
    assert pixels(objects=objects, target="basket", held="banana") > 50  # the target's star, in both views


@pytest.mark.slow
def test_a_recorded_session_replays_deterministically(cli, tmp_path):
    """Determinism: a practised simulated person's recorded session (tests/data/sim-person-pick-banana.jsonl, its
    steps' axes and events from the default session, `lila-run --fast --seed 4 --set input.seed=4`, with the
    paced bundle of issue 32) replayed on its layout with the bundled LILA model plays its inputs step for step and
    reaches the recorded result, pick-banana complete (at 53.7 s; the person closed the gripper at 27.9 s and let
    go at 52.5 s). A change to the arm, the scene or the model breaks it, and the session
    is recorded again; whether the person can do the task is the closed-loop test below."""
    trace = Path(__file__).parent / "data" / "sim-person-pick-banana.jsonl"
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--seed", "4", "--fast", "--duration", "60",
              "--ui", "none", "--set", "log.pictures=false", "--set", "session.stop_on_complete=true", "--json",
              "--log", str(tmp_path / "s"), timeout=300)
    assert res.returncode == 0, res.stderr
    recorded = [json.loads(line) for line in trace.read_text().splitlines()]
    played = [s for s in read_steps(tmp_path / "s") if not s.get("ramp")]  # not the ramp to rest after it
    assert [(s["t"], s["axes"], s["events"]) for s in played] == \
        [(r["t"], r["axes"], r.get("events", [])) for r in recorded[:len(played)]]
    summary = json.loads(res.stdout)
    assert summary["task"] == "pick-banana" and summary["subtasks"]["complete"], summary["subtasks"]
    # the same arm, scene and model complete it at the same step, with the hand where it was then
    assert summary["steps"] == 1074, summary["steps"]
    np.testing.assert_allclose(played[-1]["ee"], [0.41881, 0.38726, 0.06076], atol=2e-5)


#: the people (input.seed) and layouts (--seed) the default session's task is tried with: the first six, not chosen
PERSON_SEEDS = tuple(range(6))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "today's person with the paced bundled LILA model (issue 32) completes pick-banana for 2 of 10 people, each on "
    "its own layout (seeds 0-9, measured 2026-12-24: 4 and 7, in 53.7 and 57.5 s; four more brought the banana "
    "over the basket and did not let it go inside); of these six, 1"))
def test_the_simulated_person_completes_pick_banana_on_most_layouts(tmp_path):
    """Closed loop: the default session (`lila-run --fast`: 3 minutes of practice, then "put the banana in the
    basket" with the bundled LILA model, a minute at most), each time with another person and another layout
    (`--seed N --set input.seed=N`): more than half complete pick-banana, as practised people should manage the
    easiest task. One person on several layouts is one draw of a person: the person of seed 0 completes on 11 of
    layouts 0-15. Each session is 25-35 s of CPU. A session that fails or a wrong task is a failure, not the
    expected one."""
    from concurrent.futures import ThreadPoolExecutor

    def session(seed: int) -> dict:
        res = run("lila-run", "--fast", "--seed", str(seed), "--set", f"input.seed={seed}", "--set",
                  "log.pictures=false", "--json", "--log", str(tmp_path / str(seed)), timeout=600)
        if res.returncode != 0:
            pytest.fail(res.stderr)
        return json.loads(res.stdout)

    with ThreadPoolExecutor(3) as pool:
        summaries = list(pool.map(session, PERSON_SEEDS))
    if any(s["task"] != "pick-banana" for s in summaries):
        pytest.fail(f"tasks: {[s['task'] for s in summaries]}")
    complete = [s["seed"] for s in summaries if s["subtasks"]["complete"]]
    assert len(complete) > len(PERSON_SEEDS) / 2, [(s["seed"], s["subtasks"]) for s in summaries]


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "the newcomer pressed these keys watching the bundled model of the recipe ours; replayed with the bundle of "
    "issue 32 they do not reach the banana (reach, grasp, bring, complete all false)"))
def test_a_newcomer_s_keys_replayed_complete_pick_banana(cli, tmp_path):
    """A newcomer's keyboard session (docs/getting-started.md: the fifth try, from the page's camera and the
    terminal alone), from its reset to the banana let go in the basket: its axes and events as its steps.jsonl
    recorded them, each pause (screenshots, looking; around a press too) cut to at most 2 s. Replayed on the
    session's layout (its seed) with the bundled LILA model, the scene scores it complete (12 s of keys move the
    arm in it)."""
    trace = Path(__file__).parent / "data" / "newcomer-pick-banana.jsonl"
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--seed", "224480656", "--fast", "--duration", "55",
              "--ui", "none", "--json", "--log", str(tmp_path / "s"), timeout=300)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["task"] == "pick-banana" and summary["subtasks"]["complete"], summary["subtasks"]


def test_the_status_line_gives_way_to_typing_and_log_lines_clear_it_first():
    """While a person types an instruction the status line shows what they type (never redrawn over it); a log
    line on the terminal first clears the line it lands on; a device's speed shows on the status line."""
    import io
    import logging

    from lila_terminal.status import StatusLine

    from lila_core.cli.common import _LineFormatter

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    out = Terminal()
    line = StatusLine(stream=out)
    record = {"t": 1.0, "mode": None, "gripper": False, "events": [], "safety": [], "q": [0.0, 0.0]}
    line.step(record)
    assert "no instruction yet" in out.getvalue()
    line.for_device().typing = "instruction> put the ban"  # the keyboard, handed the line, types
    line.step(record)
    line.step(record)
    assert out.getvalue().endswith("\r\033[Kinstruction> put the ban")  # the typed line, not the status
    line.for_device().typing = None
    line.last_draw = 0.0
    line.step({**record, "events": ["speed:slow"]})
    assert "speed: slow\n" in out.getvalue() and "| speed slow |" in out.getvalue().rsplit("\n", 1)[-1]
    formatted = _LineFormatter("%(name)s: %(message)s").format(
        logging.LogRecord("lila.loop", logging.INFO, __file__, 1, "reset: the arm is home", None, None))
    assert formatted == "\r\033[Klila.loop: reset: the arm is home"


@pytest.mark.slow
def test_a_missed_grasp_and_a_mode_key_without_modes_are_said(cli, tmp_path):
    """At home the Panda's hand is high above the table: closing it grasps nothing, and the terminal says so once
    the fingers have met; the LILA controller has no modes, so the mode key is answered (the keyboard's banner says
    so too)."""
    events = {0: ["gripper"], 40: ["mode"], 50: ["gripper"]}
    trace = write_trace(tmp_path / "t.jsonl", [{"t": i * 0.05, "axes": [0.0, 0.0], "events": events.get(i, [])}
                                               for i in range(61)])
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--fast", "--duration", "3", "--ui", "terminal",
              "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    assert res.stderr.count("the gripper closed on nothing: open it and try again") == 1, res.stderr
    assert res.stderr.count(NO_MODES) == 1, res.stderr
    steps = read_steps(tmp_path / "s")
    closed = [r["gripper_width"] for r in steps if r["gripper"]]
    assert closed and closed[-1] < EMPTY_WIDTH < max(r["gripper_width"] for r in steps)


def test_the_page_shows_the_table_from_above_beside_the_camera():
    """The Panda's frames: the angled view, and a square view from straight above to its right (off: one view)."""
    from lila_panda_bullet.robot import PLUMB

    from lila_core.plugins import registry

    robot, scene, _ = robot_and_scene(registry(), "breakfast", None)
    try:
        robot.reset()
        scene.reset(7)
        both = robot.render(scale=0.25)
        robot.config = robot.config.model_copy(update={"camera_top": False})
        one = robot.render(scale=0.25)
    finally:
        robot.close()
    assert one.shape == (120, 160, 3) and both.shape == (120, 160 + 120, 3)
    top = both[:, 162:].astype(int)
    banana = np.abs(top - (230, 200, 30)).sum(axis=2) < 120  # yellow: the banana (and the yellow cup) seen from above
    assert banana.sum() > 10 and np.array_equal(both[:, :160], one)
    orange = np.abs(one.astype(int) - PLUMB).sum(axis=2) < 30  # the plumb line below the hand, and its foot
    rows = np.flatnonzero(orange.any(axis=1))
    assert orange.sum() > 20 and rows.max() - rows.min() > 20  # a line, not a dot
    corner = lambda frame: np.abs(frame[:20, 162:262].astype(int) - PLUMB).sum(axis=2) < 60  # noqa: E731
    assert corner(both).sum() > 20  # the view from above says how high the hand is


def test_the_view_from_above_says_the_hand_s_height_and_follows_it():
    from lila_panda_bullet.robot import draw_height

    from lila_core.plugins import registry

    frames = []
    for z in (0.49, 0.49, 0.06):
        frame = np.full((480, 480, 3), 200, dtype=np.uint8)
        draw_height(frame, np.array([0.5, 0.0, z]))
        frames.append(frame)
    assert np.array_equal(frames[0], frames[1]) and not np.array_equal(frames[0], frames[2])
    assert (frames[0] != 200).any(axis=2)[:60, :].sum() > 500 and not (frames[0] != 200).any(axis=2)[80:].any()
    robot, scene, _ = robot_and_scene(registry(), "breakfast", None, {"camera_plumb": False})
    try:
        robot.reset()
        scene.reset(7)
        plain = robot.render(scale=0.25)
    finally:
        robot.close()
    assert not (np.abs(plain.astype(int) - (255, 128, 0)).sum(axis=2) < 60).any()  # no line, no height


def test_the_page_s_frames_after_a_reset_show_the_objects_where_they_are():
    """The frames a display gets are drawn in a mirror of the world (another process). A reset removes the
    objects and makes them again, and PyBullet hands their ids back in another order: a mirror that only
    counted bodies drew the banana where the basket is, on every other reset (two newcomers saw the layout
    alternate). Each frame is the world as the robot's own renderer draws it, reset after reset."""
    from lila_panda_bullet import objects as obj

    from lila_core.plugins import registry

    robot, scene, _ = robot_and_scene(registry(), "breakfast", None)
    mirror = robot.renderer()
    sim = robot.sim
    try:
        for k in range(3):
            robot.reset()
            scene.reset(7)
            if k == 2:  # the same bodies where they were, their ids handed back in another order: the tray is
                # made first and gets the basket's id (as another scene's reset might make them)
                tray, basket = scene.bodies["tray"], scene.bodies["basket"]
                at = {b: sim.getBasePositionAndOrientation(b)[0] for b in (tray, basket)}
                sim.removeBody(tray)
                sim.removeBody(basket)
                scene.bodies["tray"] = obj.tray(sim, [*at[tray][:2], 0.0])
                scene.bodies["basket"] = obj.basket(sim, [*at[basket][:2], 0.0])
                assert scene.bodies["tray"] == basket
            while not mirror.request(0.25):
                time.sleep(0.01)
            deadline = time.monotonic() + 30
            while (frame := mirror.take()) is None and time.monotonic() < deadline:
                time.sleep(0.02)
            assert frame is not None and np.array_equal(frame, robot.render(scale=0.25))
    finally:
        mirror.close()
        robot.close()


def test_a_mirror_ends_at_once_beside_another():
    """The page's and the pictures' mirrors are forks of one process: a mirror that kept the other's pipes open
    kept that one's reader waiting past its end, and every re-fork (after a reset) held the loop for the
    reader's join timeout (1 s steps, seen in the browser test's session)."""
    from lila_core.plugins import registry

    robot, scene, _ = robot_and_scene(registry(), "breakfast", None)
    page, pictures = robot.renderer(), robot.renderer()
    try:
        robot.reset()
        scene.reset(7)
        assert page.request(0.25) and pictures.request(0.25)  # both forked, the second after the first
        time.sleep(1.0)
        started = time.monotonic()
        page.close()  # its mirror reads the end of its request pipe and ends, its reader with it
        assert time.monotonic() - started < 0.6  # not the reader's 1 s join timeout, then a kill
    finally:
        pictures.close()
        robot.close()


@pytest.fixture(scope="module")
def keys_from_home(tmp_path_factory: pytest.TempPathFactory) -> dict[str, np.ndarray]:
    """The hand's path (m, one row per step) over 2 s of Up, over 2 s of Down, and over 2 s of Up then 2 s of
    Down, each from home with "put the banana in the basket" and the bundled LILA model (then 0.5 s still). A
    failed session raises a RuntimeError, not an assertion, so a test that expects to fail on the model's keys
    does not hide it."""
    paths = {}
    keys = {"up": [[0.0, 1.0]] * 40, "down": [[0.0, -1.0]] * 40, "up-down": [[0.0, 1.0]] * 40 + [[0.0, -1.0]] * 40}
    for name, held in keys.items():
        folder = tmp_path_factory.mktemp(name)
        frames = held + [[0.0, 0.0]] * 10
        trace = write_trace(folder / "trace.jsonl",
                            [{"t": round(i * 0.05, 2), "axes": a} for i, a in enumerate(frames)])
        res = run("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
                  "--instruction", "put the banana in the basket", "--fast", "--duration", f"{len(frames) * 0.05:g}",
                  "--ui", "none", "--set", "log.pictures=false", "--log", str(folder / "s"), timeout=300)
        if res.returncode != 0:
            raise RuntimeError(res.stderr)
        paths[name] = np.array([r["ee"] for r in read_steps(folder / "s")])
    return {**paths, "up_moved": paths["up"][-1] - paths["up"][0], "down_moved": paths["down"][-1] - paths["down"][0]}


def _cosine(a: np.ndarray, b: np.ndarray) -> float:
    return float(a @ b) / float(np.linalg.norm(a) * np.linalg.norm(b))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "the paced bundle of issue 32: 2 s of Up move the hand (+0.03, +0.05, -0.07) m and Down (-0.04, +0.05, -0.07) m "
    "(2026-12-24); the stick's y is its latents' minor axis, which the range map does not stretch beyond the "
    "training latents"))
def test_opposite_keys_move_the_hand_opposite_ways_with_the_bundled_model(keys_from_home):
    """A newcomer's first test of a key is its opposite: from home, with "put the banana in the basket", 2 s of
    Up take the hand out, 2 s of Down back, their motions more than 104 degrees apart (the threshold set before
    the model trained with --reverse measured 116). Before --reverse, both lowered the hand toward the basket
    (cosine +0.29 between their displacements)."""
    up, down = keys_from_home["up_moved"], keys_from_home["down_moved"]
    assert up[0] > 0.15 and down[0] < -0.15, (up, down)
    assert _cosine(up, down) < -0.25, (up, down)


@pytest.mark.slow
def test_an_opposite_key_undoes_a_key_with_the_bundled_model(keys_from_home):
    """Down undoes Up, as a newcomer trying a key and then its opposite expects (issue 32's property): from home,
    the first half second of Up and of Down move the hand opposite ways (cosine ≤ −0.8), and 2 s of Up then 2 s of
    Down bring the hand back to the height it started at (within 2 cm, after Up changed it by at least 3 cm)."""
    first = 10  # steps: half a second at the loop's 20 Hz
    up, down, both = keys_from_home["up"], keys_from_home["down"], keys_from_home["up-down"]
    assert _cosine(up[first] - up[0], down[first] - down[0]) <= -0.8, (up[first] - up[0], down[first] - down[0])
    assert abs(both[40][2] - both[0][2]) >= 0.03, both[40] - both[0]  # Up changed the height
    assert abs(both[-1][2] - both[0][2]) <= 0.02, (both[0], both[40], both[-1])  # and Down brought it back


def test_the_pictures_show_which_way_the_fingers_close():
    """A bar through the plumb line's foot along the fingers' closing axis: turning the wrist a quarter turn
    turns the bar a quarter turn in the view from above (a newcomer's fingers kept closing along the banana)."""
    from lila_panda_bullet.robot import PLUMB

    from lila_core.plugins import registry

    robot, scene, _ = robot_and_scene(registry(), "breakfast", None)
    angles = []
    try:
        robot.reset()
        scene.reset(7)
        q = np.array([s[0] for s in robot.sim.getJointStates(robot.body, list(range(7)))])
        for turn in (0.0, np.pi / 2):
            robot.sim.resetJointState(robot.body, 6, q[6] - 0.6 + turn)
            top = robot.render()[:, 642:].astype(int)
            ys, xs = np.nonzero(np.abs(top - PLUMB).sum(axis=2) < 30)
            keep = ys > 60  # not the height's words in the corner
            xs, ys = xs[keep], ys[keep]
            cx, cy = np.median(xs), np.median(ys)
            bar = np.maximum(np.abs(xs - cx), np.abs(ys - cy)) > 12  # the bar's arms, not the foot's square
            cov = np.cov(np.stack([xs[bar], ys[bar]]))
            w, v = np.linalg.eigh(cov)
            assert bar.sum() > 40 and w[1] > 4 * w[0]  # a bar through the square
            angles.append(np.degrees(np.arctan2(v[1, 1], v[0, 1])) % 180)
    finally:
        robot.close()
    turned = abs(angles[1] - angles[0])
    assert 70 < min(turned, 180 - turned) < 110, angles


def test_the_instruction_question_goes_to_stderr_and_stdout_stays_the_commands(monkeypatch, capsys):
    """`lila-run` asks on the terminal; its stdout is for what the command prints (``--json``), never the question."""
    from lila_core.runner import ask_instruction

    monkeypatch.setattr("sys.stdin", io.StringIO("put the banana in the basket\n"))
    assert ask_instruction(None) == "put the banana in the basket"  # no grounding: the line as typed
    out, err = capsys.readouterr()
    assert out == "" and "What should the arm do?" in err
