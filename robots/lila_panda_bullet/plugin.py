"""Registers the panda-bullet robot (with its preset: the breakfast scene and the bundled models) and the
breakfast scene."""
from pathlib import Path

import lila_core

#: models trained on the breakfast scene by `make models`, shipped as package data
MODELS = Path(__file__).resolve().parent / "models"
#: what `--robot panda-bullet` brings: the breakfast scene, driven by LILA with the bundled model
PRESET = {"robot": {"scene": "breakfast"}, "controller": {"type": "lila"},
          "models": {name: MODELS / name for name in ("lila", "nolang", "imitation")}}


def _robot(config):  # type: ignore[no-untyped-def]
    from .robot import PandaBullet

    return PandaBullet(config)


def _scene(config):  # type: ignore[no-untyped-def]
    from .scene import BreakfastScene

    return BreakfastScene(config)


@lila_core.hookimpl
def register_robots(register):
    from .config import PandaConfig

    register("panda-bullet", _robot, config=PandaConfig, preset=PRESET)


@lila_core.hookimpl
def register_scenes(register):
    from .config import BreakfastConfig

    # the scene imports PyBullet only when built: its class's declared attributes are given here
    register("breakfast", _scene, config=BreakfastConfig, default_robot="panda-bullet", models=PRESET["models"])
