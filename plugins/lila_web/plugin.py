"""Registers the web display (``ui.type: web``) and the page's pad as an input (``input.type: web``)."""
import lila_core

from .display import WebConfig, WebDisplay
from .pad import PadConfig, WebPad


@lila_core.hookimpl
def register_displays(register):
    register("web", WebDisplay, config=WebConfig)


@lila_core.hookimpl
def register_inputs(register):
    register("web", WebPad, config=PadConfig)
