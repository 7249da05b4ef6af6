"""Registers the franka robot (a Franka Research 3 through pylibfranka)."""
import lila_core

#: what `--robot franka` brings: end-effector control (the placo QP on the FR3's kinematics); no LILA model is
#: trained for this arm yet
PRESET = {"controller": {"type": "endeff"}}


def _robot(config):  # type: ignore[no-untyped-def]
    from .robot import FrankaRobot

    return FrankaRobot(config)


@lila_core.hookimpl
def register_robots(register):
    from .config import FrankaConfig

    register("franka", _robot, config=FrankaConfig, preset=PRESET)
