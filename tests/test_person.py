"""The product's main job: the embedded default session, a person's joystick session on the Panda with the
bundled LILA model, the status a person reads, and the bundled models themselves."""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from lila_core import load_model
from lila_core.plugins import PluginManager
from conftest import BIN, read_steps

MODELS = ("lila", "nolang", "imitation")

FEEDER = r'''
import os, sys, time
from lila_core.linux_js import pack
fd = os.open(sys.argv[1], os.O_WRONLY)   # blocks until lila-run opens the FIFO
t0 = time.monotonic()
ms = lambda: int((time.monotonic() - t0) * 1000)
os.write(fd, pack(ms(), 0, 0x82, 0) + pack(ms(), 0, 0x82, 1))
for i in range(50):                      # 2.5 s of the stick held forward and a little right
    os.write(fd, pack(ms(), -30000, 0x02, 1) + pack(ms(), 8000, 0x02, 0))
    time.sleep(0.05)
os.close(fd)
'''


@pytest.mark.parametrize("name", MODELS)
def test_bundled_models_load_through_the_registry(name):
    PluginManager()
    from lila_panda_bullet.plugin import MODELS as FOLDER

    model = load_model(FOLDER / name)
    assert model.state_dim == 7 and model.latent_dim == (0 if name == "imitation" else 2)
    assert model.conditioned == (name != "nolang") and len(model.bank.utterances) >= 50
    z = np.zeros((2, model.latent_dim)) + 0.8
    emb = model.bank.embeddings[0] if model.conditioned else None
    v = model.decode(np.tile([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785], (2, 1)), z, emb)
    assert v.shape == (2, 7) and np.all(np.isfinite(v)) and np.abs(v).max() > 1e-3
    sizes = sum(p.stat().st_size for p in (FOLDER / name).iterdir())
    assert sizes < 2_000_000  # small enough to ship


@pytest.mark.slow
def test_default_session_completes_pick_banana_and_leaves_its_pictures(cli, tmp_path):
    res = cli("lila-run", "--json", "--log", str(tmp_path / "s"), timeout=180)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["task"] == "pick-banana" and summary["subtasks"]["complete"], summary
    assert summary["ended_by"] == "complete" and summary["instruction"] == "put the banana in the basket"
    for picture in ("start.png", "end.png", "trajectory.png", "episode.gif"):
        assert (tmp_path / "s" / picture).stat().st_size > 5_000, picture
    assert Image.open(tmp_path / "s" / "end.png").size == (640, 480)
    assert "pybullet build time" not in res.stdout + res.stderr


def test_joystick_session_on_the_panda_moves_the_arm_and_scores_the_scene(tmp_path):
    fifo = tmp_path / "js0"
    os.mkfifo(fifo)
    feeder = subprocess.Popen([sys.executable, "-c", FEEDER, str(fifo)])
    log = tmp_path / "session"
    res = subprocess.run([str(BIN / "lila-run"), "--robot", "panda-bullet", "--input", "joystick",
                          "--set", f"input.device={fifo}", "--instruction", "put the banana in the basket",
                          "--duration", "3", "--headless", "--json", "--log", str(log)],
                         capture_output=True, text=True, timeout=120)
    feeder.wait(timeout=10)
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)
    assert summary["task"] == "pick-banana" and set(summary["subtasks"]) == {"reach", "grasp", "bring", "complete"}
    steps = read_steps(log)
    assert steps[0]["exemplar"] and steps[0]["accepted"]
    moved = np.abs(np.asarray(steps[-1]["q"]) - np.asarray(steps[0]["q"])).max()
    assert moved > 0.05  # the bundled LILA model moved the arm
    assert "joystick" in res.stderr and "button 0 gripper" in res.stderr  # the banner told the person


def test_status_lines_report_changes_and_why_safety_holds(tmp_path):
    """The terminal display a person reads: mode and gripper changes, the instruction's answer, a joint at its
    limit, why safety holds the arm."""
    from lila_core.display import JointRange
    from lila_terminal.status import StatusLine

    out = io.StringIO()
    status = StatusLine(stream=out)
    status.start(type("Session", (), {"joints": JointRange((-1.0, -1.0), (1.0, 1.0), 0.1)})())
    status.event("started", {"controls": ["keys: arrows move"]})
    status.event("grounded", {"exemplar": "put the banana in the basket", "similarity": 0.93, "accepted": True})
    record = {"t": 1.0, "mode": "x-y", "gripper": False, "events": [], "safety": [], "q": [0.0, 0.0],
              "progress": {"reach": True, "complete": False}}
    for change in ({}, {"mode": "z-roll"}, {"gripper": True}, {"safety": ["joint_limit"], "q": [0.0, 0.95]},
                   {"safety": ["stop"]}, {"events": ["reset"]}):
        record = {**record, **change}
        status.step(record)
    text = out.getvalue()
    assert text.startswith("keys: arrows move\n")
    assert "mode: z-roll" in text and "gripper: closed" in text and "joint 2 at its limit: move away" in text
    assert "stopped (STOP)" in text and "reset: back to the home pose" in text
    assert "mode: x-y" not in text  # only changes are reported
    line = status.line(record, 2.0)
    assert "reach ✓" in line and "'put the banana in the basket' 0.93" in line
