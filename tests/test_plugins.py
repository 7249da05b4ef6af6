"""The plugin manager: entry points, registries, duplicates, broken and disabled plugins, `lila plugins`."""
from __future__ import annotations

import json
import textwrap

import pytest
from conftest import make_dist
from pydantic import BaseModel

import lila_core
from lila_core import ConfigError
from lila_core.plugins import PluginManager

INPUT_PLUGIN = textwrap.dedent('''
    import lila_core

    class Dev(lila_core.InputDevice):
        def read(self):
            return lila_core.InputFrame(axes=(0.0,))

    @lila_core.hookimpl
    def register_inputs(register):
        register("{name}", lambda cfg: Dev())
''')


def test_builtins_register_through_entry_points():
    manager = PluginManager()
    assert manager.errors == []
    names = {p.name for p in manager.plugins}
    assert {"cross2d", "direct", "replay", "keyboard"} <= names
    comp = manager.registry.get("robots", "cross2d")
    assert comp.plugin == "cross2d" and issubclass(comp.config, lila_core.RobotConfig)


class Plugin:
    def __init__(self, name: str, kind: str = "inputs"):
        self.name, self.kind = name, kind

    @lila_core.hookimpl
    def register_inputs(self, register):
        register(self.name, lambda cfg: None)


def test_duplicate_name_is_rejected_naming_both_plugins():
    manager = PluginManager(entry_points=False)
    manager.add_plugin(Plugin("pad"), "first")
    manager.add_plugin(Plugin("pad"), "second")
    assert len(manager.errors) == 1
    assert '"first"' in manager.errors[0] and '"second"' in manager.errors[0]
    assert manager.registry.get("inputs", "pad").plugin == "first"
    assert [p.name for p in manager.plugins] == ["first"]


def test_unknown_component_lists_available():
    manager = PluginManager(entry_points=False)
    manager.add_plugin(Plugin("pad"), "p")
    with pytest.raises(ConfigError, match="available: pad"):
        manager.registry.get("inputs", "joystik", where="input.type")


def test_config_must_be_a_model_and_robots_subclass_robotconfig():
    class BadRobot:
        @lila_core.hookimpl
        def register_robots(self, register):
            register("r", lambda c: None, config=BaseModel)

    manager = PluginManager(entry_points=False)
    manager.add_plugin(BadRobot(), "badrobot")
    assert "RobotConfig" in manager.errors[0] and manager.registry.find("robots", "r") is None


def test_misspelt_hook_is_a_load_error():
    class Typo:
        @lila_core.hookimpl
        def register_input(self, register):  # missing the s
            pass

    manager = PluginManager(entry_points=False)
    manager.add_plugin(Typo(), "typo")
    assert manager.errors and "typo" in manager.errors[0]


def test_failing_hook_rolls_back_the_plugin():
    class Half:
        @lila_core.hookimpl
        def register_inputs(self, register):
            register("ok-one", lambda c: None)
            raise RuntimeError("boom")

    manager = PluginManager(entry_points=False)
    manager.add_plugin(Half(), "half")
    assert manager.registry.find("inputs", "ok-one") is None
    assert manager.errors == ['Error loading plugin "half" (local 0): boom']


def test_broken_plugin_is_one_line_and_the_rest_work(tmp_path, cli):
    root = make_dist(tmp_path / "site", "acme-broken", "1.2.3", {"acme": "acme_broken"},
                     {"acme_broken": "import no_such_module_anywhere\n"})
    make_dist(tmp_path / "site", "acme-good", "0.4", {"acmegood": "acme_good"},
              {"acme_good": INPUT_PLUGIN.format(name="acme-pad")})
    res = cli("lila", "plugins", "--json", env={"PYTHONPATH": str(root)})
    assert res.returncode == 0, res.stderr
    err = [line for line in res.stderr.splitlines() if line.strip()]
    assert err == ['Error loading plugin "acme" (acme-broken 1.2.3): No module named \'no_such_module_anywhere\'']
    listing = json.loads(res.stdout)
    good = next(p for p in listing if p["name"] == "acmegood")
    assert good == {"name": "acmegood", "version": "0.4", "provides": {
        "inputs": ["acme-pad"], "robots": [], "scenes": [], "groundings": [], "models": [], "controllers": [],
        "displays": [], "datasets": []}}
    assert "replay" in {p["name"] for p in listing}


def test_duplicate_across_distributions(tmp_path, cli):
    root = tmp_path / "site"
    make_dist(root, "dup-one", "1", {"dupa": "dup_a"}, {"dup_a": INPUT_PLUGIN.format(name="replay")})
    res = cli("lila", "plugins", "--json", env={"PYTHONPATH": str(root)})
    assert res.returncode == 0
    assert 'input \'replay\' is registered by both plugin "replay" and plugin "dupa"' in res.stderr
    assert "dupa" not in {p["name"] for p in json.loads(res.stdout)}


def test_disable_plugins(tmp_path, cli):
    res = cli("lila", "plugins", "--json", env={"LILA_DISABLE_PLUGINS": "keyboard, replay"})
    names = {p["name"] for p in json.loads(res.stdout)}
    assert "keyboard" not in names and "replay" not in names and "cross2d" in names


def test_plugins_human_listing(cli):
    res = cli("lila", "plugins")
    assert res.returncode == 0 and "cross2d 0.1.0" in res.stdout and "scenes: cross" in res.stdout


def test_a_study_finds_its_simulated_person_by_declared_role_not_by_name():
    """``plays_person`` (a class attribute, or given to ``register`` for a factory function) is how a study finds
    the input its users are built from: the built-in one alone, a choice among several, never a device of
    another kind."""
    from lila_study.operators import simulated_person

    manager = PluginManager()
    assert simulated_person(manager.registry) == "sim-user"
    with pytest.raises(ConfigError, match="not a simulated person; installed: sim-user"):
        simulated_person(manager.registry, "keyboard")

    class Mine(lila_core.InputDevice):
        plays_person = True

        def read(self):
            return None

    class Plugin:
        @lila_core.hookimpl
        def register_inputs(self, register):
            register("my-person", lambda config: Mine())  # a function: the role is given to register
            register("my-class-person", Mine)

    manager.add_plugin(Plugin(), "mine")
    with pytest.raises(ConfigError, match="several simulated persons.*--user type=NAME"):
        simulated_person(manager.registry)
    assert simulated_person(manager.registry, "my-class-person") == "my-class-person"
    with pytest.raises(ConfigError, match="my-person: not a simulated person"):
        simulated_person(manager.registry, "my-person")  # a function that did not declare it
