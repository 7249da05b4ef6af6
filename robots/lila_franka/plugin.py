"""Registers the franka robot (a Franka Research 3 through pylibfranka)."""
import lila_core

#: what `--robot franka` brings: each stick axis drives one joint slowly (no LILA model is trained for this arm
#: yet, and the end-effector baseline needs a URDF of the FR3, which is not bundled)
PRESET = {"controller": {"type": "direct", "gain": 0.1}}


def _robot(config):  # type: ignore[no-untyped-def]
    from .robot import FrankaRobot

    return FrankaRobot(config)


@lila_core.hookimpl
def register_robots(register):
    from .config import FrankaConfig

    register("franka", _robot, config=FrankaConfig, preset=PRESET)
