"""The docs describe what exists: every core setup field, every hook, the README's two commands."""
import pytest

from lila_core.plugins import HookSpecs
from lila_core.robot import RobotConfig
from lila_core.safety import SafetyConfig
from lila_core.setups import LogConfig, SessionConfig
from conftest import ROOT


@pytest.mark.parametrize("model", [SafetyConfig, SessionConfig, LogConfig, RobotConfig])
def test_every_core_field_is_in_the_setups_reference(model):
    text = (ROOT / "docs" / "setups.md").read_text()
    missing = [f for f in model.model_fields if f"`{f}`" not in text]
    assert not missing


def test_every_hook_has_a_heading():
    text = (ROOT / "docs" / "interfaces.md").read_text()
    hooks = [h for h in vars(HookSpecs) if h.startswith("register_")]
    assert len(hooks) == 7 and all(f"### {h}\n" in text for h in hooks)


def test_readme_starts_with_the_two_commands():
    first_block = (ROOT / "README.md").read_text().split("```")[1]
    assert "make run" in first_block and "make test" in first_block
