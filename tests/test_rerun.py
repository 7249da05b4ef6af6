"""Sessions as rerun recordings (plugins/lila_rerun, docs/ecosystem.md): `--ui rerun --set ui.save=F.rrd` writes one
headless, `lila view SESSION_DIR` turns a session folder into one; both read back with rerun's own reader."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

pytest.importorskip("rerun", reason="rerun-sdk is not installed (pip install -e '.[rerun]')")
from conftest import read_steps, write_trace  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

pytestmark = pytest.mark.slow


def _read(path) -> tuple[Counter, list[str]]:
    """Rows per entity on the session's timeline, and every instruction line, read with rerun's reader."""
    rows, said = Counter(), []
    for chunk in RrdReader(str(path)).store().stream():
        entity = str(chunk.entity_path)
        batch = chunk.to_record_batch()
        if "session" in batch.schema.names:
            rows[entity] += batch.num_rows
        if entity == "/instruction":
            said += [line[0] for line in batch.column(batch.schema.names.index("TextLog:text")).to_pylist()]
    return rows, said


def test_a_session_is_recorded_headless_and_a_session_folder_is_viewed(cli, tmp_path):
    trace = write_trace(tmp_path / "t.jsonl", [{"t": round(i * 0.05, 2), "axes": [0.5, 0.2]} for i in range(60)])
    res = cli("lila-run", "--robot", "panda-bullet", "--input", "replay", "--set", f"input.path={trace}",
              "--instruction", "put the banana in the basket", "--fast", "--duration", "3", "--ui", "rerun",
              "--set", f"ui.save={tmp_path / 'live.rrd'}", "--log", str(tmp_path / "s"))
    assert res.returncode == 0, res.stderr
    steps = read_steps(tmp_path / "s")
    rows, said = _read(tmp_path / "live.rrd")
    for entity in ("/arm/q", "/arm/command", "/arm/command_safe", "/arm/gripper", "/tool/position"):
        assert rows[entity] == len(steps), (entity, rows)
    assert rows["/input/axes"] > 0 and rows["/safety"] >= 1 and rows["/tool/path"] >= 1 and rows["/camera"] >= 1
    assert any("'put the banana in the basket'" in line and "accepted" in line for line in said), said

    # and rerun's own loader, as its viewer opens a file, reads it without an error (headless: `rerun rrd verify`)
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(tmp_path / "live.rrd")],
                            capture_output=True, text=True, timeout=120, env={**os.environ, "HOME": str(tmp_path)})
    assert verify.returncode == 0 and "verified without error" in verify.stdout + verify.stderr, verify.stderr

    res = cli("lila", "view", str(tmp_path / "s"), "--json")
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["out"] == str(tmp_path / "s" / "session.rrd") and out["steps"] == len(steps) and out["frames"] > 0
    rows, said = _read(tmp_path / "s" / "session.rrd")
    assert rows["/arm/q"] == len(steps) and rows["/camera"] == out["frames"]
    assert any("put the banana in the basket" in line for line in said)


def test_the_viewer_without_a_display_is_one_clear_line(cli, tmp_path):
    trace = write_trace(tmp_path / "t.jsonl", [{"t": 0.0, "axes": [0.0, 0.0]}])
    res = cli("lila-run", "--robot", "cross2d", "--controller", "direct", "--input", "replay", "--set",
              f"input.path={trace}", "--fast", "--duration", "1", "--ui", "rerun", "--log", str(tmp_path / "s"),
              env={"DISPLAY": ""})
    assert res.returncode == 2 and "give --set ui.save=FILE.rrd" in res.stderr and "Traceback" not in res.stderr
    res = cli("lila", "view", str(tmp_path / "nothing"))
    assert res.returncode == 2 and "not a session folder" in res.stderr
