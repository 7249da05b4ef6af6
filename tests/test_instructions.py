"""Instructions typed during a session: grounded in the background, shown, logged; a reset says which holds."""
from __future__ import annotations

import subprocess
import time

from conftest import BIN, read_steps, run, write_trace


def test_typed_instructions_during_a_session(tmp_path):
    assert run("lila", "demos", "--scene", "cross", "--per-task", "2", "--out", str(tmp_path / "ds")).returncode == 0
    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(i * 0.05, 2), "axes": [0.2, 0.0],
                                                "events": ["reset"] if i == 70 else []} for i in range(100)])
    log = tmp_path / "s"
    proc = subprocess.Popen(
        [str(BIN / "lila-run"), "--robot", "cross2d", "--input", "replay", "--set", f"input.path={trace}",
         "--controller", "direct", "--set", "grounding.type=sbert", "--set", f"grounding.bank={tmp_path / 'ds'}",
         "--set", "session.console=true", "--instruction", "go to the top", "--duration", "5", "--log", str(log)],
        stdin=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (log / "steps.jsonl").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    proc.stdin.write("west please\n")
    proc.stdin.flush()
    time.sleep(1.0)
    proc.stdin.write("make me a sandwich\n")
    proc.stdin.flush()
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    steps = read_steps(log)
    assert steps[0]["instruction"] == "go to the top" and steps[0]["task"] == "up" and steps[0]["accepted"]
    # the typed text is logged at once; the exemplar follows when the background grounding finishes
    west = [s for s in steps if s["instruction"] == "west please" and s["exemplar"] == "go west"]
    assert west and west[0]["task"] == "left" and west[0]["accepted"]
    refused = [s for s in steps if s["instruction"] == "make me a sandwich" and s["accepted"] is False]
    assert refused
    assert "-> 'go west' (left, similarity" in err and "refused" in err and "please rephrase" in err
    reset = next(s for s in steps if "reset" in s["events"])
    # the last instruction was refused: after the reset the arm waits for one, and the reset says so
    assert reset["reset"].startswith("reset: the arm is home") and reset["reset"].endswith("give one to start")
    assert reset["reset"] in err
