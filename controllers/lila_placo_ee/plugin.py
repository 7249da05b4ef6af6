"""Registers the endeff controller, and lila-tool / nolang-tool: end-effector control driven by a tool-space
decoder."""
import lila_core

from .controller import EndEffConfig, EndEffController
from .latent import LatentToolConfig, LilaToolController, NoLangToolController


@lila_core.hookimpl
def register_controllers(register):
    register("endeff", EndEffController, config=EndEffConfig)
    register("lila-tool", LilaToolController, config=LatentToolConfig)
    register("nolang-tool", NoLangToolController, config=LatentToolConfig)
