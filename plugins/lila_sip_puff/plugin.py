"""Registers the sip-puff input."""
import lila_core

from .device import SipPuffConfig, SipPuffInput


@lila_core.hookimpl
def register_inputs(register):
    register("sip-puff", SipPuffInput, config=SipPuffConfig)
