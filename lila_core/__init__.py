"""lila_core: the contracts, plugin system, setups, control loop and safety filter of the LILA framework."""
from .clock import now
from .controller import Controller
from .display import Display, DisplaySession
from .errors import ConfigError, LilaError
from .grounding import Grounded, Grounding
from .inputs import CORE_EVENTS, InputDevice, InputFrame
from .model import LatentActionModel, NetworkSpec, TrainableNetwork
from .modelfolder import load_model
from .plugins import ModelRegister, Register, RobotRegister, hookimpl, hookspec, registry
from .robot import (
    Command,
    Physics,
    Renderer,
    RobotBackend,
    RobotConfig,
    RobotDescription,
    RobotLimits,
    RobotState,
    kinematic_urdf,
    require_physics,
)
from .scene import Scene, Subgoal
from .setups import build_component
from .view import Look, Opening, Part, PersonView, Seen, TaskSheet

__all__ = [
    "CORE_EVENTS", "Command", "ConfigError", "Controller", "Display", "DisplaySession", "Grounded", "Grounding",
    "InputDevice", "InputFrame", "LatentActionModel", "LilaError", "Look", "Opening", "Part", "PersonView", "Seen",
    "TaskSheet", "ModelRegister", "NetworkSpec", "Physics", "Register", "Renderer", "RobotBackend", "RobotConfig",
    "RobotDescription", "RobotLimits", "RobotRegister", "RobotState", "Scene", "Subgoal", "TrainableNetwork",
    "build_component", "hookimpl", "hookspec", "kinematic_urdf", "load_model", "now", "registry", "require_physics",
]
