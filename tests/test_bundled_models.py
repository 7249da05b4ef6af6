"""The bundled breakfast models are made by today's pipeline: one demonstration of each dataset they were trained
on is recorded again (today's scene, expert, loop and safety filter) and must match the fingerprint `make models`
recorded. A mismatch means the bundled models are stale: run `make models`."""
from __future__ import annotations

import json
import os

import pytest
from conftest import ROOT
from lila_data.demos import record
from lila_data.provenance import fingerprint

from lila_core.assemble import robot_and_scene
from lila_core.plugins import PluginManager

pytestmark = pytest.mark.slow
MODELS = ROOT / "robots" / "lila_panda_bullet" / "models"


@pytest.mark.parametrize("dataset", ["demos-lila", "demos-nolang", "demos-il"])
def test_the_bundled_models_come_from_today_s_demonstrations(dataset):
    recorded = json.loads((MODELS / "provenance.json").read_text())[dataset]
    how = recorded.get("recording", {})  # --until and --set of `lila demos`, as make models ran it
    robot, scene, hz = robot_and_scene(PluginManager().registry, "breakfast", None, how.get("robot"), how.get("scene"))
    try:
        rec = record(robot, scene, recorded["task"], recorded["style"], recorded["seed"], hz, ["-"],
                     whole=how.get("until") == "done")
    finally:
        robot.close()
    assert rec.completed
    assert (len(rec.demo.q), fingerprint(rec.demo.q)) == (recorded["steps"], recorded["q_sha256"]), \
        ("the bundled models were made by an older pipeline: run `make models` (or this machine's OpenBLAS "
         f"rounds otherwise: run with OPENBLAS_CORETYPE=Haswell, as `make test` does; here "
         f"{os.environ.get('OPENBLAS_CORETYPE', 'unset')})")
