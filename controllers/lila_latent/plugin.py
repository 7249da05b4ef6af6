"""Registers the lila, nolang and imitation controllers, and lila-tool / nolang-tool for tool-space decoders."""
import lila_core

from .controller import ImitationController, LearnedConfig, LilaController, NoLangController
from .tool import LilaToolController, NoLangToolController, ToolConfig


@lila_core.hookimpl
def register_controllers(register):
    register("lila", LilaController, config=LearnedConfig)
    register("nolang", NoLangController, config=LearnedConfig)
    register("imitation", ImitationController, config=LearnedConfig)
    register("lila-tool", LilaToolController, config=ToolConfig)
    register("nolang-tool", NoLangToolController, config=ToolConfig)
