"""Registers the sbert grounding and the ground / filter-annotations commands."""
import lila_core

from . import commands
from .grounding import SbertConfig, SbertGrounding


@lila_core.hookimpl
def register_groundings(register):
    register("sbert", SbertGrounding, config=SbertConfig)


@lila_core.hookimpl
def register_commands(cli):
    commands.add(cli)
