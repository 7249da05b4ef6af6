"""Registers the replay input."""
import lila_core

from .device import ReplayConfig, ReplayInput


@lila_core.hookimpl
def register_inputs(register):
    register("replay", ReplayInput, config=ReplayConfig)
