"""The house rules the architecture keeps: no built-in plugin imports another, the core imports none, and
disabling a plugin really removes it (the rest says what is missing)."""
from __future__ import annotations

import ast
import json

import pytest
from conftest import ROOT, run

FOLDERS = ("plugins", "robots", "controllers")


def packages() -> dict[str, object]:
    return {p.name: p for folder in FOLDERS for p in (ROOT / folder).iterdir() if (p / "__init__.py").is_file()}


def imported(path) -> set[str]:  # type: ignore[no-untyped-def]
    """Top-level names of every module a file imports (absolute imports only; relative ones stay inside)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_no_plugin_imports_another_and_the_core_imports_none():
    builtins = packages()
    assert {"lila_models", "lila_sbert", "lila_latent", "lila_panda_bullet", "lila_study", "lila_data"} <= set(builtins)
    offences = []
    for name, folder in builtins.items():
        for path in folder.rglob("*.py"):
            offences += [f"{path.relative_to(ROOT)} imports {m}" for m in imported(path) & set(builtins) - {name}]
    for path in (ROOT / "lila_core").rglob("*.py"):
        offences += [f"{path.relative_to(ROOT)} imports {m}" for m in imported(path) & set(builtins)]
    assert offences == []


def test_disabling_a_plugin_removes_it_and_the_rest_says_what_is_missing(tmp_path):
    env = {"LILA_DISABLE_PLUGINS": "sbert"}
    listing = run("lila", "plugins", "--json", env=env)
    assert listing.returncode == 0
    names = {p["name"] for p in json.loads(listing.stdout)}
    assert "sbert" not in names and "models" in names
    res = run("lila", "ground", "--model", str(tmp_path), "hello", env=env)
    assert res.returncode == 2 and "invalid choice: 'ground'" in res.stderr
    (tmp_path / "ds").mkdir()
    res = run("lila", "train", "--data", str(tmp_path / "ds"), "--out", str(tmp_path / "m"), env=env)
    assert res.returncode == 2 and "no grounding plugin is installed to embed the utterances" in res.stderr
    res = run("lila", "train", "--data", str(tmp_path / "ds"), "--out", str(tmp_path / "m"), "--grounding", "sbert",
              env=env)
    assert res.returncode == 2 and "unknown grounding 'sbert'" in res.stderr


@pytest.mark.parametrize("disabled,needle", [("can", "needs the can input plugin")])
def test_composed_plugins_name_what_they_miss(tmp_path, disabled, needle):
    res = run("lila-run", "--robot", "cross2d", "--controller", "direct", "--input", "sip-puff",
              "--set", "input.source=can", "--set", "input.interface=virtual", "--steps", "3",
              "--log", str(tmp_path / "s"), env={"LILA_DISABLE_PLUGINS": disabled})
    assert res.returncode == 2 and needle in res.stderr, res.stderr
