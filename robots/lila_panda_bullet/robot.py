"""The ``panda-bullet`` robot: the Panda URDF of pybullet_data, joint-velocity commands at the control rate over
240 Hz physics, a two-finger gripper, and placo kinematics for the pose and the Jacobian.

A velocity command moves a joint reference (``q_ref += v dt`` every physics step) that position control tracks
with the velocity as feed-forward, as a real arm's joint impedance does: a zero command holds the pose against
gravity, where a velocity motor holding "zero velocity" let it sag. The reference leads the joints by at most a
control period of the command's motion, so an arm pressed on the table and told to stop has no motion wound up
to spring on with when freed; a joint held still that the table pushes gives way past ``GIVE``, for the same
reason.

PyBullet runs DIRECT when headless or without a display, GUI otherwise. ``dispatch_jitter_s`` delays command
dispatch and state reads by random amounts within each control period, the uneven timing the paper's appendix
blames for imitation learning's failures on the real robot.
"""
from __future__ import annotations

import ctypes
import functools
import logging
import os
import sys
from contextlib import contextmanager

import numpy as np

from lila_core import Command, LilaError, Physics, Renderer, RobotBackend, RobotDescription, RobotLimits, RobotState

from .config import PandaConfig
from .kinematics import ARM, DQ_MAX, FINGERS, HOME, Q_MAX, Q_MIN, TOOL, PandaKinematics, urdf_path

log = logging.getLogger("lila.panda")

#: where the light comes from (a direction, world frame): nearly overhead, so the hand's
#: shadow falls on the table under it
LIGHT = (0.15, 0.25, 1.0)
#: the view from above: (target, distance, yaw, field of view), far and narrow, nearly without perspective, the
#: table's objects and the arm's reach in frame, the arm's base at the top as in the angled view
TOP_VIEW = ((0.5, 0.05, 0.0), 3.5, 90.0, 18.0)
#: the angled camera a person at the page watches: (target, distance, yaw, pitch), PyBullet's degrees
ANGLED_VIEW = ((0.38, 0.0, 0.24), 1.35, 55.0, -30.0)

#: the plumb line's colour, and the table top's height (world z) where it ends
PLUMB = (255, 128, 0)
TABLE_TOP = 0.0

ARM_JOINTS = list(range(7))
FINGER_JOINTS = [9, 10]
HAND_LINK = 8
FORCES = [87.0] * 4 + [12.0] * 3
#: how far a joint may be from its reference (rad) as it comes to a stop before the reference moves to it: the
#: command's last period of motion, wound up in an arm pressed on something, would spring it on when freed. Only
#: while it stops (a control period): a joint held still is then held at its reference, as a real arm's is, so a
#: jolt from another joint's motion is undone, not kept (up to GIVE)
HOLD = 0.002
#: the most a joint held still may be pushed from its reference before the reference gives way with it (rad): a
#: jolt from another joint's motion is undone, and a joint pushed further (by the table, as other joints drive
#: the hand into it) springs back no more than this when freed, a motion the safety filter never saw
GIVE = 0.01
OPEN, CLOSED = 0.04, 0.0
#: the joint limits as Python floats, for the drive's per-joint arithmetic
Q_MIN_F, Q_MAX_F = Q_MIN.tolist(), Q_MAX.tolist()


@contextmanager
def _quiet_stdout():
    """PyBullet's C code prints its build banner on import and connect: keep it off stdout (the command's JSON)
    and out of the person's terminal; LILA_DEBUG=1 lets it through."""
    if os.environ.get("LILA_DEBUG"):
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    sink = os.open(os.devnull, os.O_WRONLY)
    os.dup2(sink, 1)
    os.dup2(sink, 2)
    try:
        yield
    finally:
        sys.stdout.flush()
        ctypes.CDLL(None).fflush(None)  # C stdio buffers what it prints: out with it before the fds come back
        for fd, old in zip((1, 2), saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(sink)


def _pixel(point: np.ndarray, view, proj, w: int, h: int) -> np.ndarray | None:  # type: ignore[no-untyped-def]
    """Where a world point falls in a frame drawn with PyBullet's (column-major) view and projection."""
    clip = np.asarray(proj, dtype=float).reshape(4, 4).T @ np.asarray(view, dtype=float).reshape(4, 4).T \
        @ np.append(point, 1.0)
    if clip[3] <= 1e-9:
        return None  # behind the camera
    ndc = clip[:2] / clip[3]
    return np.array([(ndc[0] + 1) * w / 2, (1 - ndc[1]) * h / 2])


def _line(image: np.ndarray, a: np.ndarray, b: np.ndarray, r: int) -> None:
    h, w = image.shape[:2]
    n = int(min(np.hypot(*(b - a)), 4 * (w + h))) + 1  # a point near the camera's plane: no longer
    for x, y in np.linspace(a, b, n + 1):
        image[max(0, int(y) - r + 1):max(0, int(y) + r), max(0, int(x) - r + 1):max(0, int(x) + r)] = PLUMB


def draw_plumb(image: np.ndarray, tip: np.ndarray, view, proj,  # type: ignore[no-untyped-def]
               fingers: np.ndarray | None = None) -> None:
    """A line straight down from between the fingertips to the table, and a hollow square where it meets it,
    drawn onto the frame (not into the world, whose physics it must not touch): how long it is and where it ends
    show a person at a screen how high the hand is and over what, which one camera cannot. With ``fingers`` (the
    direction the fingers close along), a bar through the square twice as wide as the open fingers (16 cm, so that
    it shows beyond the square from above): which way they close, so a grasp can be lined up across the object
    rather than along it."""
    h, w = image.shape[:2]
    foot_w = np.array([tip[0], tip[1], TABLE_TOP])
    top, foot = _pixel(tip, view, proj, w, h), _pixel(foot_w, view, proj, w, h)
    if top is None or foot is None:
        return
    r = max(1, round(min(w, h) / 160))  # the line's half width: about 3 px in a 480-px frame
    _line(image, top, foot, r)
    dot = 3 * r
    for a, b in (((-dot, -dot), (dot, -dot)), ((dot, -dot), (dot, dot)), ((dot, dot), (-dot, dot)),
                 ((-dot, dot), (-dot, -dot))):  # a hollow square: the fingers and the object show through it
        _line(image, foot + a, foot + b, max(1, r - 1))
    if fingers is not None and np.hypot(fingers[0], fingers[1]) > 0.3:  # not for a hand turned on its side
        across = np.array([fingers[0], fingers[1], 0.0]) / np.hypot(fingers[0], fingers[1]) * 2 * OPEN
        ends = [_pixel(foot_w + sign * across, view, proj, w, h) for sign in (-1.0, 1.0)]
        if ends[0] is not None and ends[1] is not None:
            _line(image, ends[0], ends[1], max(1, r - 1))


@functools.lru_cache(maxsize=4)
def _font(size: int):  # type: ignore[no-untyped-def]
    """Pillow's own font at ``size`` px, loaded once per size (not once per frame)."""
    from PIL import ImageFont

    return ImageFont.load_default(size=size)


def draw_height(image: np.ndarray, tip: np.ndarray) -> None:
    """The hand's height above the table, written in the frame's top-left corner: the view from above shows
    where the hand is over the table but not how high, and one angled camera shows it only roughly."""
    from PIL import Image, ImageDraw

    h = image.shape[0]
    size = max(10, round(h / 22))
    text = f"hand {max(0.0, (tip[2] - TABLE_TOP) * 100):.0f} cm above the table"
    canvas = Image.fromarray(image)
    draw = ImageDraw.Draw(canvas)
    font = _font(size)
    left, top, right, bottom = draw.textbbox((size // 2, size // 2), text, font=font)
    pad = size // 4
    draw.rectangle((left - pad, top - pad, right + pad, bottom + pad), fill=(30, 30, 30))
    draw.text((size // 2, size // 2), text, fill=PLUMB, font=font)
    image[:] = np.asarray(canvas)


@functools.cache
def _bound_client(base: type) -> type:
    """PyBullet's client class, keeping each call it binds: the client looks a call up anew every time (an
    attribute search, a builtin test and a new partial), which cost as much as the drive's arithmetic per physics
    step, and more in the scene's reads of its bodies for the scoring and the person's view every control step."""

    class Bound(base):  # type: ignore[misc, valid-type]
        def __getattr__(self, name: str):  # type: ignore[no-untyped-def]
            attribute = super().__getattr__(name)
            kept = self.__dict__.setdefault("_kept", set())
            if name == "disconnect":  # the calls bound to this connection's id go with it
                for old in kept:
                    del self.__dict__[old]
                kept.clear()
            else:
                self.__dict__[name] = attribute  # found in the instance from now on: no __getattr__
                kept.add(name)
            return attribute

    return Bound


class PandaBullet(RobotBackend):
    dof = 7

    def __init__(self, config: PandaConfig):
        with _quiet_stdout():
            try:
                import pybullet
                import pybullet_data
                from pybullet_utils import bullet_client
            except ImportError:
                raise LilaError("panda-bullet needs pybullet (pip install pybullet)") from None
            gui = not config.headless and bool(os.environ.get("DISPLAY"))
            client = _bound_client(bullet_client.BulletClient)
            self.sim = client(connection_mode=pybullet.GUI if gui else pybullet.DIRECT)
        self.gui = gui
        if not config.headless and not gui:
            log.debug("no display: PyBullet runs headless (the session says where to see the arm)")
        self.config = config
        self.control_hz = config.control_hz
        self.period_steps = int(round(config.physics_hz / config.control_hz))  # physics steps per control period
        self.p = pybullet
        self._step_sim = self.sim.stepSimulation  # the calls of every physics step, bound once (_bound_client)
        self._joint_states = self.sim.getJointStates
        self._motors = self.sim.setJointMotorControlArray
        self.sim.setAdditionalSearchPath(pybullet_data.getDataPath())
        self.sim.setGravity(0, 0, -9.81)
        self.sim.setTimeStep(1.0 / config.physics_hz)
        # contact pairs solved in a fixed order: a seeded reset then steps the same whatever ran before it
        self.sim.setPhysicsEngineParameter(numSolverIterations=20, deterministicOverlappingPairs=1)
        self.table = self._table()
        self.body = self.sim.loadURDF(urdf_path(), [0, 0, 0], useFixedBase=True,
                                      flags=self.sim.URDF_USE_INERTIA_FROM_FILE)
        for j in FINGER_JOINTS:
            self.sim.changeDynamics(self.body, j, lateralFriction=1.5, spinningFriction=0.01)
        self.kin = PandaKinematics()
        self.rng = np.random.default_rng(config.seed)
        self.velocity = np.zeros(7)
        self._ref = HOME.tolist()  # the joints' reference, on Python floats (see _drive)
        self.settling = [0] * 7  # physics steps left in which a stopping joint's reference follows it
        self.pending = (self.velocity, False)
        self.gripper_closed = False
        self._fingers: bool | None = None  # the fingers' target last sent (None: send it at the next drive)
        self.t = 0.0
        self.delayed_state: RobotState | None = None
        self._physics = Physics("pybullet", self.sim, self.body, tuple(FINGER_JOINTS), HAND_LINK)

    def _table(self) -> int:
        s = self.sim
        half = [0.6, 0.7, 0.35]
        col = s.createCollisionShape(s.GEOM_BOX, halfExtents=half)
        vis = s.createVisualShape(s.GEOM_BOX, halfExtents=half, rgbaColor=[0.93, 0.93, 0.9, 1])
        return s.createMultiBody(0, col, vis, basePosition=[0.35, 0, -half[2]])

    # -- the RobotBackend contract --------------------------------------------------------------------------
    def limits(self) -> RobotLimits:
        return RobotLimits(q_min=Q_MIN, q_max=Q_MAX, dq_max=DQ_MAX, jacobian=lambda st: self.jacobian(st.q))

    def reset(self, seed: int | None = None) -> RobotState:
        rng = np.random.default_rng(seed)
        q = HOME + (rng.normal(0, self.config.reset_noise, 7) if self.config.reset_noise else 0.0)
        q = np.clip(q, Q_MIN + 0.15, Q_MAX - 0.15)
        for j, v in zip(ARM_JOINTS, q):
            self.sim.resetJointState(self.body, j, float(v), 0.0)
        for j in FINGER_JOINTS:
            self.sim.resetJointState(self.body, j, OPEN, 0.0)
        self.velocity = np.zeros(7)
        self._ref = q.tolist()
        self.settling = [0] * 7
        self.gripper_closed = False
        self._fingers = None
        self.pending = (self.velocity, False)  # a command from before the reset is never applied after it
        self._drive(self.velocity.tolist(), False)
        self.delayed_state = None
        self.t = 0.0  # a new episode: its own time, and its own jitter draws (repeatable with a seed)
        # the episode's seed and the robot's own, drawn apart from the reset noise's
        self.rng = np.random.default_rng(self.config.seed if seed is None else [seed, self.config.seed, 1])
        for hook in self._physics.after_step:
            hook(False)
        return self.state()

    @property
    def q_ref(self) -> np.ndarray:
        """The joints' reference that position control tracks."""
        return np.array(self._ref)

    def _drive(self, velocity: list[float], closed: bool) -> None:
        """One physics step's motor targets: the reference advanced by the velocity and kept within one control
        period of that velocity of the measured joints, so a blocked arm winds up no more motion than the
        command's next period; a joint coming to a stop more than HOLD from its reference is held where it is
        (for a control period; after that its reference holds, giving way only past GIVE); and within the joint
        limits, where the velocity's feed-forward stops too.

        Worked joint by joint on Python floats (the same operations, in the same order, as on arrays): it runs
        every physics step, where numpy's per-call cost on seven numbers was most of the arm's time. The fingers'
        target is sent only when it changes (PyBullet keeps a motor's target)."""
        hz, physics_hz, steps = self.control_hz, self.config.physics_hz, self.period_steps
        refs, settling = self._ref, self.settling
        targets, feeds = [0.0] * 7, [0.0] * 7
        for i, (st, v, ref) in enumerate(zip(self._joint_states(self.body, ARM_JOINTS), velocity, refs)):
            q = st[0]
            if v == 0.0:
                stopping = settling[i] > 0  # the control period (all of it) after the joint's last motion
                settling[i] = max(settling[i] - 1, 0)
                free = q if stopping and abs(ref - q) > HOLD else min(max(ref, q - GIVE), q + GIVE)
            else:
                settling[i] = steps
                lead = abs(v) / hz
                free = min(max(ref + v / physics_hz, q - lead), q + lead)
            target = min(max(free, Q_MIN_F[i]), Q_MAX_F[i])
            targets[i], feeds[i] = target, v if target == free else 0.0
        self._ref = targets
        self._motors(self.body, ARM_JOINTS, self.p.POSITION_CONTROL, targetPositions=targets, targetVelocities=feeds,
                     forces=FORCES)
        if closed != self._fingers:
            self._fingers = closed
            self._motors(self.body, FINGER_JOINTS, self.p.POSITION_CONTROL,
                         targetPositions=[CLOSED if closed else OPEN] * 2, forces=[40.0, 40.0])

    def apply(self, command: Command) -> None:
        v = np.zeros(7) if command.joint_velocity is None else np.asarray(command.joint_velocity, dtype=float)
        if v.shape != (7,) or not np.all(np.isfinite(v)):
            v = np.zeros(7)  # the safety filter never lets this through; a backend still refuses it
        # gripper None: the hand as it is (a session sends None until the person first uses the gripper)
        self.pending = (v, self.pending[1] if command.gripper is None else bool(command.gripper))

    def step(self, dt: float) -> None:
        v, closed = self.pending
        substeps = max(1, int(round(dt * self.config.physics_hz)))  # simulated time follows dt
        jitter = self.config.dispatch_jitter_s
        late = int(round(self.rng.uniform(0, jitter) * self.config.physics_hz)) if jitter else 0
        read_at = substeps - 1 - (int(round(self.rng.uniform(0, jitter) * self.config.physics_hz))
                                       if jitter else 0)
        self.delayed_state = None
        speeds = self.velocity.tolist()
        for k in range(substeps):
            if k == min(late, substeps - 1):
                self.velocity, self.gripper_closed = v, closed
                speeds = v.tolist()
            self._drive(speeds, self.gripper_closed)
            self._step_sim()
            if jitter and k == max(0, read_at):
                self.delayed_state = self._read()
        self.t += dt
        for hook in self._physics.after_step:  # a scene attaches what both fingers hold, lets go on opening
            hook(self.gripper_closed)

    def _read(self) -> RobotState:
        states = self._joint_states(self.body, ARM_JOINTS + FINGER_JOINTS)
        q = np.array([s[0] for s in states[:7]])
        dq = np.array([s[1] for s in states[:7]])
        width = float(states[7][0] + states[8][0])
        return RobotState(q=q, dq=dq, ee_pose=self.kin.pose(q), gripper=width, t=self.t)

    def state(self) -> RobotState:
        return self.delayed_state if self.delayed_state is not None else self._read()

    def forward(self, q: np.ndarray) -> np.ndarray:
        return self.kin.pose(np.asarray(q, dtype=float))

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        return self.kin.jacobian(np.asarray(q, dtype=float))

    def description(self) -> RobotDescription:
        return RobotDescription(urdf_path(), tuple(ARM), TOOL, tuple(FINGERS))

    def physics(self) -> Physics:
        return self._physics

    def close(self) -> None:
        try:
            self.sim.disconnect()
        except Exception:
            pass

    # -- pictures ----------------------------------------------------------------------------------------------
    def renderer(self) -> Renderer | None:
        """Frames from a mirror process (see :mod:`.mirror`); None with the GUI window (its own view is live)
        or where processes cannot fork."""
        if self.gui or not hasattr(os, "fork"):
            return None
        from .mirror import MirrorRenderer

        return MirrorRenderer(self)

    def render(self, target=ANGLED_VIEW[0], distance: float = ANGLED_VIEW[1], yaw: float = ANGLED_VIEW[2],  # type: ignore[no-untyped-def]
               pitch: float = ANGLED_VIEW[3], scale: float = 1.0):
        """An RGB frame (uint8) from the headless renderer, ``scale`` × the configured camera size: the angled
        view with shadows (the hand's shadow on the table is how a person at a screen judges its height) and,
        with ``camera_top``, a square view from straight above to its right (where the hand is over the table:
        one angled camera hides left-right and front-back), so H × (W + H) × 3."""
        c = self.config
        w, h = max(32, int(c.camera_width * scale)), max(32, int(c.camera_height * scale))
        # the hand as it is in this world (a mirror's joints are set, not stepped): the plumb line's top
        T = self.kin.tool_T(np.array([st[0] for st in self.sim.getJointStates(self.body, ARM_JOINTS)]))
        plumb = (T[:3, 3], T[:3, 1]) if c.camera_plumb else None  # the tool's y: the fingers' closing axis
        image = self._view(w, h, target, distance, yaw, pitch, fov=55.0, plumb=plumb)
        if not c.camera_top:
            return image
        top = self._view(h, h, *TOP_VIEW[:3], -89.9, fov=TOP_VIEW[3], plumb=plumb)
        if plumb is not None:
            draw_height(top, plumb[0])
        top[:, :2] = 40  # a dark seam between the two views
        return np.concatenate([image, top], axis=1)

    def _view(self, w: int, h: int, target, distance: float, yaw: float, pitch: float, fov: float,  # type: ignore[no-untyped-def]
              plumb=None) -> np.ndarray:
        s = self.sim
        view = s.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0, 2)
        proj = s.computeProjectionMatrixFOV(fov, w / h, 0.05, 8.0)
        _, _, rgba, _, _ = s.getCameraImage(w, h, view, proj, renderer=s.ER_TINY_RENDERER, shadow=1,
                                            lightDirection=LIGHT)
        image = np.array(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
        if plumb is not None:
            draw_plumb(image, np.asarray(plumb[0], dtype=float), view, proj, np.asarray(plumb[1], dtype=float))
        return image
