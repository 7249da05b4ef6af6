"""Registers the three model architectures and the train / bench train commands (torch loads on first use)."""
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


@lila_core.hookimpl
def register_models(register):
    for arch in ("lila", "nolang", "imitation"):
        register(arch, _factory(arch), config=ModelConfig)


@lila_core.hookimpl
def register_commands(cli):
    from . import commands

    commands.add(cli)
