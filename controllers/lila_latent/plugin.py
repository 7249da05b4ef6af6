"""Registers the lila, nolang and imitation controllers."""
import lila_core

from .controller import ImitationController, LearnedConfig, LilaController, NoLangController


@lila_core.hookimpl
def register_controllers(register):
    register("lila", LilaController, config=LearnedConfig)
    register("nolang", NoLangController, config=LearnedConfig)
    register("imitation", ImitationController, config=LearnedConfig)
