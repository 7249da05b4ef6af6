"""A third-party package written only from docs/writing-a-plugin.md: built, installed, listed, driven."""
from __future__ import annotations

import json
import re
import subprocess
import sys

from conftest import ROOT, read_steps, run


def extract_files(markdown: str) -> dict[str, str]:
    """The code blocks the guide marks with ``<!-- file: NAME -->``."""
    pattern = re.compile(r"<!-- file: (\S+) -->\n```\w*\n(.*?)```", re.S)
    return {name: body for name, body in pattern.findall(markdown)}


def test_plugin_from_the_docs(tmp_path):
    files = extract_files((ROOT / "docs" / "writing-a-plugin.md").read_text())
    assert set(files) == {"pyproject.toml", "lila_sine.py"}
    pkg = tmp_path / "lila-sine"
    pkg.mkdir()
    for name, body in files.items():
        (pkg / name).write_text(body)
    target = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(target), str(pkg)], check=True, capture_output=True, timeout=300)
    env = {"PYTHONPATH": str(target)}

    listing = run("lila", "plugins", "--json", env=env)
    assert listing.returncode == 0 and listing.stderr == ""
    sine = next(p for p in json.loads(listing.stdout) if p["name"] == "sine")
    assert sine["version"] == "1.0.0" and sine["provides"]["inputs"] == ["sine"]

    log = tmp_path / "session"
    res = run("lila-run", "--robot", "cross2d", "--input", "sine", "--controller", "direct", "--steps", "40",
              "--headless", "--log", str(log), "--set", "input.tap_every_s=0.5", env=env)
    assert res.returncode == 0, res.stderr
    steps = read_steps(log)
    assert len(steps) == 40
    assert any(abs(s["axes"][0]) > 0.3 for s in steps) and any("gripper" in s["events"] for s in steps)
    assert max(abs(s["q"][0]) for s in steps) > 0.05  # the device really moved the robot

    bad = run("lila-run", "--input", "sine", "--set", "input.frequency_hz=0", "--steps", "5",
              "--log", str(tmp_path / "bad"), env=env)
    assert bad.returncode == 2 and "input.frequency_hz: Input should be greater than 0" in bad.stderr
