"""lila_core: the contracts, plugin system, setups, control loop and safety filter of the LILA framework."""
from .clock import now
from .controller import Controller
from .errors import ConfigError, LilaError
from .grounding import Grounded, Grounding
from .inputs import CORE_EVENTS, InputDevice, InputFrame
from .model import LatentActionModel
from .plugins import hookimpl, hookspec
from .robot import Command, RobotBackend, RobotConfig, RobotLimits, RobotState
from .scene import Scene, Subgoal

__all__ = [
    "CORE_EVENTS", "Command", "ConfigError", "Controller", "Grounded", "Grounding", "InputDevice", "InputFrame",
    "LatentActionModel", "LilaError", "RobotBackend", "RobotConfig", "RobotLimits", "RobotState", "Scene",
    "Subgoal", "hookimpl", "hookspec", "now",
]
