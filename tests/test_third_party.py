"""Third-party packages written only from the docs: the guide's input device and decoder, and a decoder written
from the documented contract alone (docs/interfaces.md). Each is built, installed, listed and driven through the
real commands."""
from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
from conftest import ROOT, make_dist, read_steps, run, write_trace

from lila_core.datasets import Dataset, Demo

HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


def extract_files(markdown: str) -> dict[str, str]:
    """The code blocks the guide marks with ``<!-- file: PACKAGE/NAME -->``."""
    pattern = re.compile(r"<!-- file: (\S+) -->\n```\w*\n(.*?)```", re.S)
    return {name: body for name, body in pattern.findall(markdown)}


def install_from_guide(tmp_path, package: str) -> dict[str, str]:  # type: ignore[no-untyped-def]
    files = {k: v for k, v in extract_files((ROOT / "docs" / "writing-a-plugin.md").read_text()).items()
             if k.startswith(package + "/")}
    assert {f.split("/", 1)[1] for f in files} >= {"pyproject.toml"}
    for name, body in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(body)
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(tmp_path / package)], check=True, capture_output=True, timeout=300)
    return {"PYTHONPATH": str(target)}


def test_input_plugin_from_the_guide(tmp_path):
    env = install_from_guide(tmp_path, "lila-sine")
    listing = run("lila", "plugins", "--json", env=env)
    assert listing.returncode == 0 and listing.stderr == ""
    sine = next(p for p in json.loads(listing.stdout) if p["name"] == "sine")
    assert sine["version"] == "1.0.0" and sine["provides"]["inputs"] == ["sine"]

    log = tmp_path / "session"
    res = run("lila-run", "--robot", "cross2d", "--input", "sine", "--controller", "direct", "--steps", "40",
              "--headless", "--log", str(log), "--set", "input.tap_every_s=0.5", env=env)
    assert res.returncode == 0, res.stderr
    steps = [s for s in read_steps(log) if not s.get("ramp")]
    assert len(steps) == 40
    assert any(abs(s["axes"][0]) > 0.3 for s in steps) and any("gripper" in s["events"] for s in steps)
    assert max(abs(s["q"][0]) for s in steps) > 0.05  # the device really moved the robot

    bad = run("lila-run", "--input", "sine", "--set", "input.frequency_hz=0", "--steps", "5",
              "--log", str(tmp_path / "bad"), env=env)
    assert bad.returncode == 2 and "input.frequency_hz: Input should be greater than 0" in bad.stderr


def panda_dataset(folder, n=6, t=40):  # type: ignore[no-untyped-def]
    """Seven-joint demonstrations near the Panda's home pose: joint 0 sweeps one way or the other."""
    rng = np.random.default_rng(0)
    demos = []
    for k in range(n):
        q = np.repeat(HOME[None], t, axis=0)
        q[:, 0] += (1 if k % 2 else -1) * np.linspace(0, 0.6, t)
        demos.append(Demo("sweep", q + rng.normal(0, 0.002, q.shape), ["sweep the arm", "turn the base"]))
    return Dataset(demos, 20.0).save(folder)


def drive_panda(tmp_path, model, env, axes=(0.9, 0.0)):  # type: ignore[no-untyped-def]
    trace = write_trace(tmp_path / "push.jsonl", [{"t": round(k * 0.05, 2), "axes": list(axes)} for k in range(40)])
    log = tmp_path / f"run-{model.name}"
    res = run("lila-run", "--robot", "panda-bullet", "--controller", "nolang", "--model", str(model),
              "--input", "replay", "--set", f"input.path={trace}", "--steps", "40", "--fast", "--headless",
              "--log", str(log), env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    return read_steps(log)


def test_decoder_plugin_from_the_guide_trains_and_drives_the_arm(tmp_path):
    env = install_from_guide(tmp_path, "lila-lindec")
    listing = run("lila", "plugins", "--json", env=env)
    lindec = next(p for p in json.loads(listing.stdout) if p["name"] == "lindec")
    assert lindec["provides"]["models"] == ["lindec"]
    data = panda_dataset(tmp_path / "ds")
    res = run("lila", "train", "--data", str(data), "--arch", "lindec", "--epochs", "3", "--group-size", "32",
              "--out", str(tmp_path / "lindec"), "--json", env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "lindec" / "model.json").read_text())["arch"] == "lindec"
    # its factory would not know to read the hand's state: refused before any training
    hand = run("lila", "train", "--data", str(data), "--arch", "lindec", "--hand", "--out", str(tmp_path / "h"),
               env=env)
    assert hand.returncode == 2 and "--hand: only the built-in" in hand.stderr and not (tmp_path / "h").exists()
    steps = drive_panda(tmp_path, tmp_path / "lindec", env)
    assert abs(steps[-1]["q"][0] - steps[0]["q"][0]) > 0.02  # the decoder swept the base joint
    without = run("lila-run", "--robot", "panda-bullet", "--controller", "nolang", "--model",
                  str(tmp_path / "lindec"), "--input", "keyboard", "--steps", "2", "--headless",
                  "--log", str(tmp_path / "x"))
    assert without.returncode == 2 and "no installed plugin registers that architecture" in without.stderr


DOCS_ONLY = textwrap.dedent('''
    """A decoder written from docs/interfaces.md alone: model.json names the arch and carries a direction."""
    import json
    from pathlib import Path

    import numpy as np
    from pydantic import BaseModel

    import lila_core


    class Config(BaseModel):
        path: Path


    class Direction(lila_core.LatentActionModel):
        conditioned = False

        def __init__(self, config):
            meta = json.loads((config.path / "model.json").read_text())
            self.direction = np.asarray(meta["direction"], dtype=float)
            self.state_dim, self.latent_dim = len(self.direction), 2

        def decode(self, state, z, embedding):
            return np.asarray(z)[:, :1] * self.direction[None] * 0.4


    @lila_core.hookimpl
    def register_models(register):
        register("direction", Direction, config=Config)
''')


def test_decoder_written_from_the_design_alone(tmp_path):
    site = make_dist(tmp_path / "site", "lila-direction", "0.1.0", {"direction": "lila_direction"},
                     {"lila_direction": DOCS_ONLY})
    env = {"PYTHONPATH": str(site)}
    listing = run("lila", "plugins", "--json", env=env)
    plugin = next(p for p in json.loads(listing.stdout) if p["name"] == "direction")
    assert plugin["provides"]["models"] == ["direction"]
    model = tmp_path / "direction"
    model.mkdir()
    (model / "model.json").write_text(json.dumps({"arch": "direction", "direction": [0, 0, 0, 0, 0, 0, 1]}))
    steps = drive_panda(tmp_path, model, env)
    moved = np.abs(np.asarray(steps[-1]["q"]) - np.asarray(steps[0]["q"]))
    assert moved[6] > 0.2 and moved[:6].max() < 0.05  # only the wrist joint turned, as the decoder says


def test_display_plugin_from_the_guide(tmp_path):
    """The guide's fence: a third-party display that watches every step, sends STOP through its session when
    the hand leaves the box, and keeps a journal of the session's events."""
    env = install_from_guide(tmp_path, "lila-fence")
    listing = run("lila", "plugins", "--json", env=env)
    fence = next(p for p in json.loads(listing.stdout) if p["name"] == "fence")
    assert fence["provides"]["displays"] == ["fence"]

    trace = write_trace(tmp_path / "push.jsonl", [{"t": k * 0.05, "axes": [1.0, 0.0]} for k in range(120)])
    log, journal = tmp_path / "session", tmp_path / "carer.txt"
    res = run("lila-run", "--robot", "cross2d", "--input", "replay", "--set", f"input.path={trace}",
              "--controller", "direct", "--steps", "120", "--headless", "--log", str(log), "--ui", "fence",
              "--set", "ui.high=[0.1,2,2]", "--set", f"ui.journal={journal}", env=env)
    assert res.returncode == 0, res.stderr
    steps = [s for s in read_steps(log) if not s.get("ramp")]
    stop = next(i for i, s in enumerate(steps) if "stop" in s["events"])
    assert steps[stop]["ee"][0] > 0.1  # sent after the hand crossed the fence
    assert all("stop" in s["safety"] for s in steps[stop:])  # and latched: the arm stays stopped
    assert abs(steps[-1]["q"][0] - steps[stop + 10]["q"][0]) < 1e-3
    text = journal.read_text()
    assert "the hand left the fence" in text and "session ended (steps) after 120 steps" in text
