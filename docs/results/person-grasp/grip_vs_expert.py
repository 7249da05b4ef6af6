"""A work script, not a command of the project: for each breakfast task at five layouts (seeds 0-4), the angle
(rad) between the expert's orientation at its last waypoint before the grasp and the grip the simulated person
lines up for (``TaskPlan.grip_orientation``, seen from that pose and from the home pose), and the angle between the
expert's grasp orientation and the home pose's.

    .venv/bin/python docs/results/person-grasp/grip_vs_expert.py
"""
import numpy as np
from lila_panda_bullet.expert import _matrix
from lila_panda_bullet.kinematics import HOME
from lila_simuser.config import SimUserConfig
from lila_simuser.plan import TaskPlan, turn_error
from scipy.spatial.transform import Rotation

from lila_core.assemble import robot_and_scene
from lila_core.plugins import PluginManager
from lila_core.view import Look, Seen


def main() -> None:
    robot, scene, _ = robot_and_scene(PluginManager().registry, "breakfast", None)
    home = robot.kin.tool_T(HOME)[:3, :3]
    try:
        for task in scene.tasks:
            if scene.sheet(task).kind == "reach":
                continue
            seen_there, seen_home, from_home = [], [], []
            for seed in range(5):
                robot.reset(seed)
                scene.reset(seed)
                scene.arrange(task)
                goals = scene.subgoals(task)
                pre = [g for g in goals[:[g.kind for g in goals].index("grasp")] if g.kind == "move"][-1]
                sheet = scene.sheet(task)
                objects = {name: Seen(*map(tuple, scene.sim.getBasePositionAndOrientation(scene.bodies[name])))
                           for name in (sheet.object, sheet.target)}
                expert = _matrix(pre.orientation)
                plan = TaskPlan(sheet, SimUserConfig())
                for start, out in ((expert, seen_there), (home, seen_home)):
                    look = Look(t=0.0, q=(0.0,) * 7, tool=(*pre.position, *Rotation.from_matrix(start).as_quat()),
                                gripper=0.08, gripper_closed=False, objects=objects)
                    out.append(float(turn_error(expert, plan.grip_orientation(look))))
                from_home.append(float(turn_error(expert, home)))
            print(f"{task}: the person's grip against the expert's, seen from the expert's pose "
                  f"{np.round(seen_there, 2).tolist()}, from home {np.round(seen_home, 2).tolist()}; "
                  f"the expert's grasp against home {np.round(from_home, 2).tolist()}")
    finally:
        robot.close()


if __name__ == "__main__":
    main()
