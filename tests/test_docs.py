"""The docs describe what exists: every core setup field, every hook with its signature and summary, every
public interface method, the README's two commands."""
import inspect

import pytest
from conftest import ROOT

import lila_core
from lila_core.plugins import HookSpecs
from lila_core.robot import RobotConfig
from lila_core.safety import SafetyConfig
from lila_core.setups import LogConfig, SessionConfig

INTERFACES = {"InputDevice": lila_core.InputDevice, "Grounding": lila_core.Grounding,
              "LatentActionModel": lila_core.LatentActionModel, "Controller": lila_core.Controller,
              "RobotBackend": lila_core.RobotBackend, "Scene": lila_core.Scene, "Display": lila_core.Display,
              "DisplaySession": lila_core.DisplaySession, "Renderer": lila_core.Renderer}


def sections(text: str, level: str) -> dict[str, str]:
    """Heading -> body, for headings of one level (``## `` or ``### ``)."""
    out, name = {}, None
    for line in text.splitlines():
        if line.startswith(level):
            name = line[len(level):].strip()
            out[name] = ""
        elif line.startswith("#") and len(line) - len(line.lstrip("#")) <= len(level.strip()):
            name = None
        elif name is not None:
            out[name] += line + "\n"
    return out


def signature(fn) -> str:  # type: ignore[no-untyped-def]
    return f"{fn.__name__}({', '.join(p for p in inspect.signature(fn).parameters if p != 'self')})"


@pytest.mark.parametrize("model", [SafetyConfig, SessionConfig, LogConfig, RobotConfig])
def test_every_core_field_is_in_the_setups_reference(model):
    text = (ROOT / "docs" / "setups.md").read_text()
    missing = [f for f in model.model_fields if f"`{f}`" not in text]
    assert not missing


def test_hooks_are_documented_with_their_signature_and_summary():
    """As datasette does: a heading per hook with its exact signature, here also the spec's summary line."""
    docs = sections((ROOT / "docs" / "interfaces.md").read_text(), "### ")
    hooks = {n: f for n, f in vars(HookSpecs).items() if n.startswith("register_")}
    assert len(hooks) >= 7
    for fn in hooks.values():
        heading = signature(fn)
        assert heading in docs, f"no heading '### {heading}' in docs/interfaces.md"
        summary = inspect.getdoc(fn).splitlines()[0]
        assert summary in docs[heading], f"{heading}: the docs do not start with the spec's {summary!r}"


def test_hookspecs_document_every_argument():
    for name, fn in vars(HookSpecs).items():
        if name.startswith("register_"):
            args = [p for p in inspect.signature(fn).parameters if p != "self"]
            assert all(f":param {a}:" in inspect.getdoc(fn) for a in args), name
            assert all(p.annotation is not inspect.Parameter.empty for p in inspect.signature(fn).parameters.values()
                       if p.name != "self"), f"{name} is not annotated"


@pytest.mark.parametrize("name", sorted(INTERFACES))
def test_every_public_interface_method_is_documented(name):
    text = (ROOT / "docs" / "interfaces.md").read_text()
    body = "".join(b for heading, b in sections(text, "## ").items() if name in heading)
    assert body, f"no section for {name} in docs/interfaces.md"
    cls = INTERFACES[name]
    methods = [signature(f) for n, f in vars(cls).items() if not n.startswith("_") and inspect.isfunction(f)]
    missing = [m for m in methods if f"`{m}`" not in body]
    assert not missing, f"{name}: {missing} not in its section of docs/interfaces.md"
    declared = [a for a in vars(cls).get("__annotations__", {}) if not a.startswith("_")]  # optional attributes
    undocumented = [a for a in declared if f"`{a}`" not in body and f"`{a} = " not in body]
    assert not undocumented, f"{name}: attributes {undocumented} not in its section of docs/interfaces.md"


def test_readme_starts_with_the_two_commands():
    first_block = (ROOT / "README.md").read_text().split("```")[1]
    assert "make run" in first_block and "make test" in first_block
