"""Registers the built-in architectures (trainable by `lila train`) and the train / bench train commands.

torch loads on first use, not when the plugin is listed.
"""
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

import lila_core


class ModelConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    path: Path = Field(description="model folder (model.json + model.safetensors)")


def _factory(arch: str):  # type: ignore[no-untyped-def]
    def build(config: ModelConfig):  # type: ignore[no-untyped-def]
        from .runtime import TrainedModel

        return TrainedModel.from_folder(config.path, arch)
    return build


def _network(arch: str):  # type: ignore[no-untyped-def]
    def make(spec):  # type: ignore[no-untyped-def]
        from .nets import network

        return network(arch)(spec)
    return make


@lila_core.hookimpl
def register_models(register):
    for arch in ("lila", "nolang", "imitation", "lila-odd", "nolang-odd", "lila-tool", "nolang-tool"):  # nets.ARCHS
        register(arch, _factory(arch), config=ModelConfig, network=_network(arch))


@lila_core.hookimpl
def register_commands(cli):
    from . import commands

    commands.add(cli)
