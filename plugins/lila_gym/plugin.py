"""Registers the ``gym`` input: the agent of a gymnasium environment (lila_gym.env)."""
import lila_core

from .device import ActionInput


@lila_core.hookimpl
def register_inputs(register):
    register("gym", ActionInput)


@lila_core.hookimpl
def register_commands(cli):
    from . import bench

    bench.add(cli)
