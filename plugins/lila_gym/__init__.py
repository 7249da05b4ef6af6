"""gymnasium environments of LILA's sessions (``lila_gym.env``). Importing this package registers them:

    import gymnasium, lila_gym
    env = gymnasium.make("lila/PandaBreakfast-v0", task="pick-banana", control="lila")

or, without the import, ``gymnasium.make("lila_gym:lila/PandaBreakfast-v0", ...)``. ``lila/Session-v0`` takes
any installed robot and scene (``robot=``, ``scene=``).
"""
from __future__ import annotations

from types import ModuleType

ENVS = {"lila/PandaBreakfast-v0": {"robot": "panda-bullet", "scene": "breakfast"}, "lila/Session-v0": {}}

gymnasium: ModuleType | None
try:  # the `gym` extra; without it the plugin still loads (its `gym` input), and no environment is registered
    import gymnasium
except ImportError:
    gymnasium = None

if gymnasium is not None:
    for _id, _kwargs in ENVS.items():
        if _id not in gymnasium.registry:
            gymnasium.register(_id, entry_point="lila_gym.env:LilaEnv", kwargs=_kwargs)
