"""`lila pace`: one full-deflection speed for every learned stick control, measured along demonstrations and
stored in model.json, which the decoder then applies."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from lila_placo_ee.controller import EndEffConfig
from lila_study import pace

from lila_core import LilaError, load_model

BUNDLED = Path(__file__).resolve().parents[1] / "robots" / "lila_panda_bullet" / "models"


def _copy(src: Path, dst: Path, pace_field: object = None) -> Path:
    shutil.copytree(src, dst)
    meta = json.loads((dst / "model.json").read_text())
    meta.pop("pace", None)
    if pace_field is not None:
        meta["pace"] = pace_field
    (dst / "model.json").write_text(json.dumps(meta))
    return dst


def test_the_target_is_end_effector_control_s_full_deflection_speed():
    assert pace.TARGET_M_S == EndEffConfig().linear_speed


def test_the_pace_gain_multiplies_what_the_decoder_commands(tmp_path):
    plain = load_model(_copy(BUNDLED / "nolang", tmp_path / "plain"))
    doubled = load_model(_copy(BUNDLED / "nolang", tmp_path / "doubled", {"gain": 2.0}))
    q = np.array([[0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8]], dtype=np.float32)
    z = np.array([[0.7, -0.4]], dtype=np.float32)
    a, b = plain.decode(q, z, None), doubled.decode(q, z, None)
    assert np.linalg.norm(a) > 1e-3
    np.testing.assert_allclose(b, 2.0 * a, rtol=1e-6)


@pytest.mark.parametrize("bad", [{"gain": -1.0}, {"gain": "fast"}, {"gain": float("nan")}, 3.0, {}])
def test_a_malformed_pace_is_named(tmp_path, bad):
    folder = _copy(BUNDLED / "nolang", tmp_path / "bad", bad)
    with pytest.raises(LilaError, match="pace"):
        load_model(folder)


def test_lila_pace_brings_a_model_to_the_target_and_keeps_it_there(cli, tmp_path):
    demos = tmp_path / "demos"
    rec = cli("lila", "demos", "--scene", "breakfast", "--tasks", "pick-banana", "--per-task", "1", "--style", "il",
              "--seed", "1000", "--out", str(demos), timeout=300)
    assert rec.returncode == 0, rec.stderr
    model = _copy(BUNDLED / "lila", tmp_path / "lila")
    args = ("--scene", "breakfast", "--demos", str(demos), "--tasks", "pick-banana", "--json")
    measured = cli("lila", "pace", str(model), *args, timeout=300)
    assert measured.returncode == 0, measured.stderr
    first = json.loads(measured.stdout)[str(model)]
    assert first["gain_before"] == 1.0 and "pace" not in json.loads((model / "model.json").read_text())
    assert abs(first["gain"] * first["speed_m_s"] - pace.TARGET_M_S) < 1e-9
    written = cli("lila", "pace", str(model), *args, "--write", timeout=300)
    assert written.returncode == 0, written.stderr
    # the progress names the model and the measurement (several models, each measured twice, said "pace" only)
    assert f"pace {model}: 1 of 1 done" in measured.stderr, measured.stderr
    assert f"pace {model} (measured again with the pace written): 1 of 1 done" in written.stderr, written.stderr
    after = json.loads(written.stdout)[str(model)]
    assert abs(after["speed_after_m_s"] - pace.TARGET_M_S) < 0.02 * pace.TARGET_M_S
    stored = json.loads((model / "model.json").read_text())["pace"]
    assert stored["gain"] == pytest.approx(first["gain"]) and stored["target_m_s"] == pace.TARGET_M_S
    again = json.loads(cli("lila", "pace", str(model), *args, timeout=300).stdout)[str(model)]
    assert again["gain"] == pytest.approx(stored["gain"], rel=0.02)  # already at the target: the same gain
    slower = cli("lila", "pace", str(model), *args, "--target", "0", timeout=60)
    assert slower.returncode == 2 and "--target" in slower.stderr


def test_a_failed_or_missed_write_leaves_the_folder_as_it_was(tmp_path):
    import argparse

    from lila_study.inspect_command import method_for

    from lila_core.cli.common import load_plugins

    model = _copy(BUNDLED / "nolang", tmp_path / "nolang")
    before = (model / "model.json").read_text()
    args = argparse.Namespace(target=pace.TARGET_M_S, demos=str(tmp_path / "demos"), scene="breakfast")
    registry = load_plugins(report=False).registry

    def interrupted(prepared):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        pace._write_checked(registry, method_for(model), model, json.loads(before), 2.0, args, interrupted)
    assert (model / "model.json").read_text().replace(" ", "").replace("\n", "") == \
        before.replace(" ", "").replace("\n", "")
    with pytest.raises(LilaError, match="measured 4 times.*does not apply"):  # whatever the gain, the same speed
        pace._write_checked(registry, method_for(model), model, json.loads(before), 2.0, args,
                            lambda prepared: {"pick-banana": 0.5 * pace.TARGET_M_S})
    assert "pace" not in json.loads((model / "model.json").read_text())


def test_a_speed_not_proportional_to_the_gain_is_corrected_until_it_is_at_the_target(tmp_path):
    """A decoder through a QP slows its faster motions a little (limits, the singularity guard): the gain that a
    proportional model would need is corrected by the speed measured with it, and the one written gives the
    target."""
    import argparse

    from lila_study.inspect_command import method_for

    from lila_core.cli.common import load_plugins

    model = _copy(BUNDLED / "nolang", tmp_path / "nolang")
    args = argparse.Namespace(target=pace.TARGET_M_S, demos=str(tmp_path / "demos"), scene="breakfast")
    registry = load_plugins(report=False).registry

    def sublinear(prepared):  # 0.05 m/s at gain 1, growing as the gain to the power 0.8
        gain = json.loads((model / "model.json").read_text())["pace"]["gain"]
        return {"pick-banana": 0.05 * gain ** 0.8}

    first = pace.TARGET_M_S / 0.05  # what a proportional speed would need: 20 % slow with it
    meta = json.loads((model / "model.json").read_text())
    gain, after = pace._write_checked(registry, method_for(model), model, meta, first, args, sublinear)
    assert gain > first and abs(after - pace.TARGET_M_S) <= pace.TOLERANCE * pace.TARGET_M_S
    assert json.loads((model / "model.json").read_text())["pace"]["gain"] == pytest.approx(gain)

    def saturating(prepared):  # never faster than 0.1 m/s, whatever the gain
        gain = json.loads((model / "model.json").read_text())["pace"]["gain"]
        return {"pick-banana": min(0.1, 0.03 * gain)}

    with pytest.raises(LilaError, match="did not come to the target"):
        pace._write_checked(registry, method_for(model), model, meta, 2.0, args, saturating)
    assert "pace" not in json.loads((model / "model.json").read_text())


def test_an_infinite_target_is_refused(cli, tmp_path):
    res = cli("lila", "pace", str(BUNDLED / "nolang"), "--scene", "breakfast", "--demos", str(tmp_path),
              "--target", "inf", timeout=60)
    assert res.returncode == 2 and "finite" in res.stderr
