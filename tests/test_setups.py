"""Setups: extends, overrides, and every broken setup ending with status 2 and one line naming the field."""
from __future__ import annotations

import pytest
import yaml
from conftest import ROOT

from lila_core import ConfigError
from lila_core.plugins import PluginManager
from lila_core.setups import apply_overrides, build, load_file, parse_override


@pytest.fixture(scope="module")
def registry():
    return PluginManager().registry


def test_extends_deep_merges_relative_to_the_file(tmp_path):
    (tmp_path / "base").mkdir()
    (tmp_path / "base" / "robot.yaml").write_text("robot: {type: cross2d, control_hz: 10, extent: 2.0}\n")
    (tmp_path / "base" / "safety.yaml").write_text("safety: {speed_scale: 0.3}\n")
    (tmp_path / "mine.yaml").write_text(
        "extends: [base/robot.yaml, base/safety.yaml]\nrobot: {control_hz: 30}\nsafety: {input_timeout_s: 0.2}\n")
    data = load_file(tmp_path / "mine.yaml")
    assert data["robot"] == {"type": "cross2d", "control_hz": 30, "extent": 2.0}
    assert data["safety"] == {"speed_scale": 0.3, "input_timeout_s": 0.2}


def test_extends_cycle_is_an_error(tmp_path):
    (tmp_path / "a.yaml").write_text("extends: b.yaml\n")
    (tmp_path / "b.yaml").write_text("extends: a.yaml\n")
    with pytest.raises(ConfigError, match="extends itself"):
        load_file(tmp_path / "a.yaml")


def test_overrides_parse_yaml_values_and_type_change_resets_section():
    data = {"input": {"type": "joystick", "deadband": 0.1}, "robot": {"type": "cross2d"}}
    out = apply_overrides(data, [parse_override("input.type=keyboard"), parse_override("robot.control_hz=30"),
                                 parse_override("input.speed=0.5")])
    assert out["input"] == {"type": "keyboard", "speed": 0.5}
    assert out["robot"] == {"type": "cross2d", "control_hz": 30}
    assert data["input"]["type"] == "joystick"  # the original is untouched


def test_a_valid_setup_builds(registry, tmp_path):
    trace = tmp_path / "t.jsonl"
    trace.write_text('{"t": 0, "axes": [1, 0]}\n')
    setup = build({"robot": {"type": "cross2d", "scene": "cross", "control_hz": 25},
                   "input": {"type": "replay", "path": str(trace)}, "controller": {"type": "direct"},
                   "safety": {"speed_scale": 0.4}}, registry)
    assert setup.robot.config.control_hz == 25 and setup.scene.component.name == "cross"
    assert setup.safety.speed_scale == 0.4 and setup.grounding is None


@pytest.mark.parametrize("data, expected", [
    ({"robot": {"type": "cross2d", "colour": "red"}}, "robot.colour: unknown key"),
    ({"robot": {"type": "cross2d", "control_hz": "fast"}}, "robot.control_hz: Input should be a valid number"),
    ({"robot": {"type": "cross2d", "control_hz": -5}}, "robot.control_hz: Input should be greater than 0"),
    ({"robot": {"type": "crosss"}}, "robot.type: unknown robot 'crosss'; available: cross2d"),
    ({"robot": {"type": "cross2d", "scene": "kitchen"}}, "robot.scene.type: unknown scene 'kitchen'"),
    ({"robot": {"type": "cross2d"}, "safety": {"speed_scale": 3}}, "safety.speed_scale: Input should be less"),
    ({"robot": {"type": "cross2d"}, "robots": {}}, "robots: unknown section"),
    ({"robot": {"control_hz": 20}}, "robot.type: missing; available: cross2d"),
    ({"robot": "cross2d"}, "robot: must be a mapping"),
    # a validator's own sentence, as it wrote it (pydantic's "Value error, " prefix dropped)
    ({"controller": {"type": "endeff", "halt_manipulability": 0.01}},
     "controller: slow_manipulability (0.004) must be above halt_manipulability (0.01)"),
])
def test_each_problem_names_its_field(registry, data, expected):
    base = {"robot": {"type": "cross2d"}, "input": {"type": "keyboard"}, "controller": {"type": "direct"}}
    with pytest.raises(ConfigError) as err:
        build({**base, **data}, registry)
    assert any(p.startswith(expected) for p in err.value.problems), err.value.problems


def test_settings_without_their_section_s_type_say_how_to_choose_it(registry):
    """A newcomer's ``--set ui.frame_scale=1`` alone failed with "ui.type: missing" and no way on."""
    base = {"robot": {"type": "cross2d"}, "input": {"type": "keyboard"}, "controller": {"type": "direct"}}
    with pytest.raises(ConfigError) as err:
        build({**base, "ui": {"frame_scale": 1}}, registry)
    assert any(p.startswith("ui.type: missing") and p.endswith("--set ui.type=NAME, or --ui NAME)")
               for p in err.value.problems), err.value.problems


def test_a_misspelled_robot_is_said_once_not_the_sections_its_preset_would_supply(cli, tmp_path):
    """``--robot panda-bulet`` printed a knock-on "controller: missing" (a known robot's preset chooses it);
    a section no preset chooses, the input, is still a problem of its own."""
    res = cli("lila-run", "--robot", "panda-bulet", "--input", "keyboard", "--log", str(tmp_path / "s"))
    _one_error_line(res, "robot.type: unknown robot 'panda-bulet'")
    res = cli("lila-run", "--robot", "panda-bulet", "--log", str(tmp_path / "s"))
    assert res.returncode == 2 and "controller: missing" not in res.stderr
    assert "input: missing" in res.stderr and "unknown robot 'panda-bulet'" in res.stderr
    assert "--input NAME" in res.stderr  # and how to give one


def test_a_folder_without_a_model_is_a_usage_error_everywhere(cli, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    ground = cli("lila", "ground", "--model", str(empty), "put the banana in the basket")
    assert ground.returncode == 2 and "--model:" in ground.stderr and "Traceback" not in ground.stderr
    run = cli("lila-run", "--model", str(empty), "--fast", "--steps", "2", "--log", str(tmp_path / "s"))
    assert run.returncode == 2 and "controller.model:" in run.stderr


def _one_error_line(res, fragment: str) -> None:
    assert res.returncode == 2, (res.returncode, res.stderr)
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    assert fragment in lines[0] and "Traceback" not in res.stderr


@pytest.mark.parametrize("args, fragment", [
    (["--set", "robot.control_hz=abc"],
     "robot.control_hz: Input should be a valid number, unable to parse string as a number (got 'abc')"),
    (["--set", "robot.wheels=4"], "robot.wheels: unknown key for robot 'cross2d'"),
    (["--input", "joystik"],
     "input.type: unknown input 'joystik'; available: can, gym, joystick, keyboard, replay, sim-user, sip-puff"),
    (["--set", "safety.max_joint_accel=0"], "safety.max_joint_accel: Input should be greater than 0"),
    (["--set", "session.duration=60"], "session.duration: unknown key; known: console, duration_s, fast,"),
    (["--set", "input.path=/nonexistent/trace.jsonl"], "input.path: Path does not point to a file"),
    (["--set", "session.task=diagonal"], "session.task: unknown task 'diagonal' for scene 'cross'"),
    (["--set", "robot.control_hz"], "expected KEY=VALUE"),
    (["--config", "/nonexistent/setup.yaml"], "/nonexistent/setup.yaml: no such setup file"),
])
def test_cli_config_errors(cli, tmp_path, args, fragment):
    base = [] if "--config" in args else ["--config", "setups/cross-right.yaml"]
    res = cli("lila-run", *base, *args, "--log", str(tmp_path / "s"), cwd=ROOT)
    _one_error_line(res, fragment)


def test_cli_malformed_yaml(cli, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("robot:\n  type: cross2d\n   control_hz: 20\n")
    res = cli("lila-run", "--config", str(bad))
    _one_error_line(res, f"{bad}:3:")
    assert "malformed YAML" in res.stderr


def test_cli_usage_error_is_status_2(cli):
    res = cli("lila-run", "--steps", "ten")
    assert res.returncode == 2 and "invalid int value" in res.stderr


def test_paths_are_relative_to_the_file_that_states_them(cli, tmp_path):
    """A setup outside the repository extends the cross replay setup: its trace is found next to that file, a
    path this file states is resolved next to it, and the session's saved setup records both absolute."""
    mine = tmp_path / "elsewhere" / "mine.yaml"
    mine.parent.mkdir()
    mine.write_text(f"extends: {ROOT / 'setups' / 'cross-replay.yaml'}\nlog: {{dir: runs/mine}}\n")
    res = cli("lila-run", "--config", str(mine), "--steps", "5", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    folder = mine.parent / "runs" / "mine"
    saved = yaml.safe_load((folder / "setup.yaml").read_text())
    assert saved["input"]["path"] == str(ROOT / "setups" / "traces" / "cross-up.jsonl")
    assert saved["log"]["dir"] == str(folder)


def test_robot_preset_brings_scene_controller_and_bundled_models():
    registry = PluginManager().registry
    setup = build({"robot": {"type": "panda-bullet"}, "input": {"type": "keyboard"}}, registry)
    assert setup.scene.component.name == "breakfast" and setup.controller.component.name == "lila"
    assert setup.controller.config.model.name == "lila" and setup.grounding.component.name == "sbert"
    endeff = build({"robot": {"type": "panda-bullet"}, "input": {"type": "keyboard"},
                    "controller": {"type": "endeff"}}, registry)
    assert endeff.controller.component.name == "endeff" and endeff.grounding is None  # the model went too
    nolang = build({"robot": {"type": "panda-bullet"}, "input": {"type": "keyboard"},
                    "controller": {"type": "nolang"}}, registry)
    assert nolang.controller.config.model.name == "nolang"
    mine = build({"robot": {"type": "panda-bullet", "scene": None}, "input": {"type": "keyboard"},
                  "controller": {"type": "direct"}}, registry)
    assert mine.scene is None  # a setup's own field wins over the preset


def test_the_preset_s_scene_takes_settings_and_a_top_level_scene_is_pointed_to_it(registry):
    """`--set robot.scene.randomize=...` beside the preset's `robot.scene: breakfast` lost the scene's type, and
    `--set scene.KEY=VALUE` (as the tools take it) was an unknown section with no word of where the scene is."""
    over = apply_overrides({"robot": {"type": "panda-bullet"}, "input": {"type": "keyboard"}},
                           [parse_override("robot.scene.randomize=0.01")])
    setup = build(over, registry)
    assert setup.scene.component.name == "breakfast" and setup.scene.config.randomize == 0.01
    named = apply_overrides({"robot": {"type": "cross2d", "scene": "cross"}}, [parse_override("robot.scene.x=1")])
    assert named["robot"]["scene"] == {"type": "cross", "x": 1}  # as a setup file names it
    with pytest.raises(ConfigError, match="session.instruction is not a section"):  # no other text is a component
        apply_overrides({"session": {"instruction": "go"}}, [parse_override("session.instruction.x=1")])
    with pytest.raises(ConfigError, match=r"scene: unknown section.*robot\.scene\.KEY=VALUE"):
        build({**over, "scene": {"randomize": 0.01}}, registry)


def test_a_missing_field_says_what_it_is(registry):
    """`input.path: Field required` named no trace file: the field's own description follows."""
    with pytest.raises(ConfigError, match="input.path: Field required: the JSON-lines trace"):
        build({"robot": {"type": "cross2d", "scene": "cross"}, "input": {"type": "replay"},
               "controller": {"type": "direct"}}, registry)


def test_secrets_are_never_written_to_the_session_folder(registry):
    """A field a component declares secret (the page's token) is kept as ``<set>`` in the saved setup."""
    data = {"robot": {"type": "cross2d", "scene": "cross"}, "input": {"type": "keyboard"},
            "controller": {"type": "direct"}, "ui": {"type": "web", "token": "a-very-secret-token"}}
    setup = build(data, registry)
    assert setup.ui.config.token.get_secret_value() == "a-very-secret-token"
    recorded = yaml.safe_dump(setup.recorded())
    assert "a-very-secret-token" not in recorded and yaml.safe_load(recorded)["ui"]["token"] == "<set>"
    assert setup.data["ui"]["token"] == "a-very-secret-token"  # the session itself still has it
