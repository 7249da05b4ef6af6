"""Shared fixtures: the real-data path, a CLI runner (subprocesses, as a user runs them), replay traces."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MPLBACKEND", "Agg")
# torch's oneDNN kernels chosen by CPU round differently with AVX-512 (tests/README.md, "Bit for bit"); read at its
# first use, so set before any test imports torch, and inherited by every lila-run a test starts
os.environ.setdefault("ONEDNN_MAX_CPU_ISA", "AVX2")
# one embedding cache per test session: the first use really runs the model, later ones reuse its vectors
os.environ["LILA_CACHE"] = tempfile.mkdtemp(prefix="lila-cache-")
# the suite started as a background job (`make test-slow &`) inherits SIGINT ignored, and so would every lila-run it
# starts, which keeps an ignored SIGINT ignored by design: the tests that press Ctrl-C press it as at a terminal
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
#: the original release's data/ folder (tests that need it skip without it); see tests/README.md
LILA_DATA = next((Path(p) for p in (os.environ.get("LILA_DATA"), ROOT / "data" / "lila-release" / "data")
                  if p and Path(p).is_dir()), ROOT.parent / "shared" / "lila-data")


def run(cmd: str, *args: str, env: dict | None = None, timeout: float = 120, input: str | None = None,
        cwd: Path | None = None) -> subprocess.CompletedProcess:
    """Run a console script of this venv (``lila``, ``lila-run``) and capture its output."""
    full_env = {**os.environ, **(env or {})}
    return subprocess.run([str(BIN / cmd), *args], capture_output=True, text=True, timeout=timeout,
                          env=full_env, input=input, cwd=cwd)


def http_status(url: str, headers: dict | None = None) -> int:
    """The HTTP status a GET of ``url`` gets (errors included)."""
    import urllib.error
    import urllib.request

    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {}), timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def write_trace(path: Path, lines: list) -> Path:
    """A replay trace; dict items become JSON lines, str items are written verbatim (for malformed lines)."""
    path.write_text("".join((item if isinstance(item, str) else json.dumps(item)) + "\n" for item in lines))
    return path


def read_steps(folder: Path) -> list[dict]:
    return [json.loads(line) for line in (folder / "steps.jsonl").read_text().splitlines()]


@pytest.fixture
def cli():
    return run


def make_dist(root: Path, dist: str, version: str, entry_points: dict[str, str], modules: dict[str, str]) -> Path:
    """An installed distribution on disk (dist-info + modules), found through PYTHONPATH=root like any other."""
    root.mkdir(parents=True, exist_ok=True)
    info = root / f"{dist.replace('-', '_')}-{version}.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: {version}\n")
    (info / "entry_points.txt").write_text("[lila]\n" + "".join(f"{k} = {v}\n" for k, v in entry_points.items()))
    for name, source in modules.items():
        (root / f"{name}.py").write_text(source)
    return root
