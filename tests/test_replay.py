"""The replay input and, through it, the loop under adversarial input (the core issue's acceptance check)."""
from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest
from conftest import read_steps, write_trace
from lila_replay.device import ReplayConfig, ReplayInput

from lila_core import clock

DT = 0.05
CAP = 0.5  # cross2d: speed_scale 0.5 × max_speed 1.0


def span(t0: float, t1: float, axes, events=()) -> list[dict]:
    n = int(round((t1 - t0) / DT)) + 1
    return [{"t": round(t0 + i * DT, 3), "axes": axes, "events": list(events)} for i in range(n)]


def hostile_trace() -> list:
    return [
        *span(0.0, 0.5, [1e12, -1e12]),                      # huge values
        "this is not json",                                    # malformed lines: no input
        '{"t": "soon", "axes": [1, 1]}',
        '{"t": 0.65, "axes": ["x", 1]}',
        '{"t": 0.7, "axes": [1, 1], "events": "stop"}',
        *span(0.75, 1.2, [0.5, 0.5]),
        # 1.25 .. 2.0: silence
        *span(2.0, 2.45, [0.5, 0.0]),
        {"t": 2.5, "axes": [float("nan"), 0.0]},              # NaN latches until reset
        *span(2.55, 3.0, [0.5, 0.0]),
        {"t": 3.05, "axes": [0.0, 0.0], "events": ["reset"]},
        *span(3.1, 3.5, [0.5, 0.0]),
        {"t": 3.55, "axes": [float("inf"), -float("inf")]},   # inf latches too
        {"t": 3.6, "axes": [0.0, 0.0], "events": ["reset"]},
        *span(3.65, 4.0, [-1.0, 0.0]),
        {"t": 4.05, "axes": [0.0, 0.0], "events": ["stop"]},  # stop latches until reset
        *span(4.1, 4.5, [1.0, 1.0]),
        {"t": 4.55, "axes": [0.0, 0.0], "events": ["reset"]},
        *span(4.6, 5.0, [1.0, 1.0]),
    ]


def window(steps, t0, t1):
    return [s for s in steps if t0 - 1e-6 <= s["t"] < t1 - 1e-6]


def test_adversarial_replay_never_produces_an_unsafe_command(cli, tmp_path):
    trace = write_trace(tmp_path / "hostile.jsonl", hostile_trace())
    res = cli("lila-run", "--robot", "cross2d", "--input", "replay", "--set", f"input.path={trace}",
              "--controller", "direct", "--duration", "6", "--fast", "--headless", "--json",
              "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    assert res.stderr.count("malformed line") == 4
    steps = read_steps(tmp_path / "s")
    assert len(steps) == 120
    previous = np.zeros(2)
    for s in steps:
        v = np.array(s["cmd_safe"], dtype=float)
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= CAP + 1e-9), s
        assert np.all(np.abs(v - previous) <= 5.0 * DT + 1e-9) or "reset" in s["events"], s
        assert all(x is not None and math.isfinite(x) for x in s["q"])
        previous = v
    moving = lambda ss: any(np.any(s["cmd_safe"]) for s in ss)  # noqa: E731
    still = lambda ss: all(not np.any(s["cmd_safe"]) for s in ss)  # noqa: E731
    assert moving(window(steps, 0.1, 0.5)) and max(abs(s["cmd_safe"][0]) for s in steps[:11]) == CAP
    # silence: a ramp to zero within the timeout plus the ramp, then still
    assert still(window(steps, 1.25 + 0.1 + 3 * DT, 2.0))
    assert all("stale_input" in s["safety"] for s in window(steps, 1.4, 2.0))
    # NaN: zero and latched until the reset at 3.05, even though good input follows
    nan_steps = window(steps, 2.5, 3.05)
    assert still(nan_steps[1:]) and all("nonfinite" in s["safety"] for s in nan_steps)
    assert nan_steps[0]["axes"][0] is None  # logged as sent (null), never as an invalid JSON NaN
    assert moving(window(steps, 3.1, 3.5))
    assert still(window(steps, 3.55 + 0.05, 3.6)) and moving(window(steps, 3.7, 4.0))
    stop_steps = window(steps, 4.05, 4.55)
    assert all("stop" in s["safety"] for s in stop_steps) and still(stop_steps[3:])
    assert moving(window(steps, 4.6, 5.0))
    assert still(window(steps, 5.3, 6.0))  # the trace ended: silence again
    summary = json.loads(res.stdout)
    assert summary["safety_events"]["nonfinite"] >= 11 and summary["safety_events"]["stop"] >= 10


def test_replay_emits_on_the_loop_clock_and_merges_events(tmp_path):
    trace = write_trace(tmp_path / "t.jsonl", [
        {"t": 0.0, "axes": [0.1]}, {"t": 0.01, "axes": [0.2], "events": ["gripper"]},
        {"t": 0.02, "axes": [0.3]}, {"t": 0.5, "axes": [0.4], "events": ["mode"]}])
    sim = clock.SimClock()
    with clock.use(sim):
        dev = ReplayInput(ReplayConfig(path=trace))
        dev.open()
        sim.t = 2.0  # the session starts a while after the device opened: the trace plays from its first read
        assert dev.read().axes == (0.1,)
        sim.t = 2.05
        frame = dev.read()
        assert frame.axes == (0.3,) and frame.events == {"gripper"}  # newest axes, no event lost
        assert dev.read() is None  # each line once: a gap is silence
        sim.t = 2.5
        assert dev.read().events == {"mode"}


def test_the_end_of_a_trace_is_said_once(tmp_path, caplog):
    """After its last line a trace sends nothing and the loop holds the arm ("no fresh input"): the replay says
    why, once, and a trace that loops never ends."""
    trace = write_trace(tmp_path / "t.jsonl", [{"t": 0.0, "axes": [1.0]}, {"t": 0.1, "axes": [0.0]}])
    said = {}
    for loop in (False, True):
        caplog.clear()
        sim = clock.SimClock()
        with clock.use(sim), caplog.at_level(logging.INFO, logger="lila.replay"):
            dev = ReplayInput(ReplayConfig(path=trace, loop=loop))
            dev.open()
            for k in range(10):
                sim.t = k * 0.06
                dev.read()
        said[loop] = [r.getMessage() for r in caplog.records if "the trace ended" in r.getMessage()]
    assert said[False] == ["the trace ended at 0.10 s; no input after it, so the arm is held"]
    assert said[True] == []


def test_replay_loops_when_asked(tmp_path):
    trace = write_trace(tmp_path / "t.jsonl", [{"t": 0.0, "axes": [1.0]}, {"t": 0.1, "axes": [-1.0]}])
    sim = clock.SimClock()
    with clock.use(sim):
        dev = ReplayInput(ReplayConfig(path=trace, loop=True))
        dev.open()
        seen = []
        for k in range(8):
            sim.t = k * 0.06
            f = dev.read()
            seen.append(None if f is None else f.axes[0])
    assert seen.count(1.0) >= 2 and seen.count(-1.0) >= 2


def test_an_instruction_in_the_trace_is_typed_into_the_session_when_it_plays(cli, tmp_path):
    lines = [{"t": round(i * 0.05, 2), "axes": [0.0, 0.0]} for i in range(40)]
    lines[20]["instruction"] = "pour the cereal into the bowl"
    lines[30]["instruction"] = 7  # not a text: that line is no input, said with its number
    trace = write_trace(tmp_path / "t.jsonl", lines)
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--fast", "--duration", "2", "--log",
              str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    assert "t.jsonl:31: malformed line" in res.stderr and "instruction is not a text" in res.stderr
    said = [r["instruction"] for r in read_steps(tmp_path / "s")]
    assert said[0] == "put the banana in the basket" and said[-1] == "pour the cereal into the bowl"


def test_a_session_s_steps_replay_as_they_were_played(cli, tmp_path):
    """A session's steps.jsonl is a trace: the same axes and events at the same times, its silences kept, and
    an instruction typed where it changed (the session's first one given again with --instruction)."""
    lines = [{"t": round(i * 0.05, 2), "axes": [0.6, -0.3] if i < 20 else [0.0, 0.4]} for i in range(30)]
    lines += [{"t": round(2.0 + i * 0.05, 2), "axes": [-0.5, 0.0]} for i in range(10)]  # after 0.5 s of silence
    lines[5]["events"], lines[25]["events"] = ["gripper"], ["gripper"]
    lines[12]["instruction"] = "pour the cereal into the bowl"
    common = ("--robot", "panda-bullet", "--input", "replay", "--instruction", "put the banana in the basket",
              "--fast", "--duration", "2.5")
    first = cli("lila-run", *common, "--set", f"input.path={write_trace(tmp_path / 't.jsonl', lines)}",
                "--log", str(tmp_path / "a"))
    assert first.returncode == 0, first.stderr
    again = cli("lila-run", *common, "--set", f"input.path={tmp_path / 'a' / 'steps.jsonl'}", "--log",
                str(tmp_path / "b"))
    assert again.returncode == 0, again.stderr
    assert "malformed" not in again.stderr  # a step without a frame is a silence, not a bad line
    grounded = [line for line in again.stderr.splitlines() if "instruction 'pour the cereal" in line]
    assert len(grounded) == 1, again.stderr  # typed once, where it changed, not at every step after
    a, b = read_steps(tmp_path / "a"), read_steps(tmp_path / "b")
    assert any(r["axes"] is None for r in a)  # the silence
    for key in ("t", "axes", "events", "instruction", "task"):
        assert [r[key] for r in a] == [r[key] for r in b], key
    assert np.abs(np.array([r["q"] for r in a]) - np.array([r["q"] for r in b])).max() < 1e-9


def test_a_session_s_buttons_and_words_between_frames_replay_too(cli, tmp_path):
    """Steps of a session without a frame (the page's pad idle) still carry what was pressed on the page and
    what was typed: both replay at their step; the first record's instruction (the session's own, even on a
    step without a frame) is not typed again."""
    said = "put the banana in the basket"
    record = {"q": [0.0] * 7, "mode": None, "instruction": said}
    steps = [{**record, "t": round(i * 0.05, 2), "axes": None, "events": []} for i in range(40)]
    for i in range(5, 15):
        steps[i]["axes"] = [0.0, 0.5]
    steps[20]["events"] = ["gripper"]  # the page's Gripper button, the pad idle
    for i in range(30, 40):
        steps[i]["instruction"] = "pour the cereal into the bowl"  # typed in the page's box at step 30
    trace = write_trace(tmp_path / "steps.jsonl", steps)
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", said, "--fast", "--duration", "2", "--ui", "none", "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    replayed = read_steps(tmp_path / "s")
    closed = [r["t"] for r in replayed if r["gripper"]]
    assert closed and abs(closed[0] - 1.0) < 0.03  # pressed at its step (steps are 0.05 s apart)
    assert next(r["t"] for r in replayed if r["instruction"] != said) == pytest.approx(1.5, abs=0.06)
    assert res.stderr.count(f"instruction {said!r}") == 1, res.stderr  # the session's own, grounded once
