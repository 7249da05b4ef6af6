"""Camera frames drawn in a mirror process, so the control loop never waits on PyBullet's software renderer
(40–70 ms a frame here, longer than a 20 Hz control period, and it holds the GIL).

The mirror is a fork of the session's process: it starts with an exact copy of the simulated world. For each
frame the loop's thread sends a snapshot (every body's pose and joint positions, about 0.5 ms to take); the
mirror poses its copy, renders and sends the pixels back, where a reader thread keeps the newest. When bodies
are added, removed or made again (marbles poured into a scene, a reset's new objects), the mirror is forked
afresh. The mirror runs nothing but
PyBullet and pipe I/O: none of the parent's threads exist in it.
"""
from __future__ import annotations

import os
import pickle
import signal
import struct
import threading
import warnings
from typing import Any

import numpy as np

from lila_core import Renderer

_HEAD = struct.Struct("<I")


def _read_exact(fd: int, n: int) -> bytes | None:
    chunks, left = [], n
    while left:
        chunk = os.read(fd, left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _send(fd: int, payload: bytes) -> None:
    view = memoryview(_HEAD.pack(len(payload)) + payload)
    while view:
        view = view[os.write(fd, view):]


def snapshot(sim: Any) -> list[tuple]:
    """Every body's id, base pose and joint positions."""
    out = []
    for k in range(sim.getNumBodies()):
        body = sim.getBodyUniqueId(k)
        pos, orn = sim.getBasePositionAndOrientation(body)
        n = sim.getNumJoints(body)
        q = tuple(s[0] for s in sim.getJointStates(body, range(n))) if n else ()
        out.append((body, pos, orn, q))
    return out


def bodies(sim: Any) -> tuple:
    """Which bodies the world holds, each by its id and its look (its visual shapes' kind, size and colour).
    PyBullet reuses the ids of removed bodies, in another order (a scene's reset that removes its objects and
    makes them again gets them back reversed): the count and the ids alone would not show that the mirror's
    body 4 is no longer the banana."""
    out = []
    for k in range(sim.getNumBodies()):
        body = sim.getBodyUniqueId(k)
        out.append((body, tuple((v[2], tuple(v[3]), tuple(v[7])) for v in sim.getVisualShapeData(body))))
    return tuple(out)


def _close_all_but(*keep: int) -> None:
    """In a new mirror: every descriptor it inherited but its own two pipes closed. Another mirror's pipes among
    them (the page's and the pictures' mirrors are forks of the same process) would keep that mirror's frame
    pipe open after it ends, and its reader, waiting for the end of it, would hold the loop's thread for the
    whole of its join timeout at every re-fork (seen: 1 s steps after a reset)."""
    try:
        fds = [int(name) for name in os.listdir("/proc/self/fd")]
    except OSError:
        fds = list(range(3, 1024))
    for fd in fds:
        if fd > 2 and fd not in keep:
            try:
                os.close(fd)
            except OSError:
                pass


def _mirror(robot: Any, requests: int, frames: int) -> None:
    """The mirror's whole life: pose, render, send, until the parent closes the pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the session's to handle
    sim = robot.sim
    while (head := _read_exact(requests, _HEAD.size)) is not None:
        body = _read_exact(requests, _HEAD.unpack(head)[0])
        if body is None:
            break
        world, scale = pickle.loads(body)
        for b, pos, orn, q in world:
            sim.resetBasePositionAndOrientation(b, pos, orn)
            for j, v in enumerate(q):
                sim.resetJointState(b, j, v)
        image = np.ascontiguousarray(robot.render(scale=scale))
        _send(frames, struct.pack("<II", *image.shape[:2]) + image.tobytes())


class MirrorRenderer(Renderer):
    def __init__(self, robot: Any):
        self.robot = robot
        self.pid: int | None = None
        self.bodies: tuple = ()
        self.requests = -1
        self.busy = False
        self.latest: np.ndarray | None = None
        self.lock = threading.Lock()
        self.reader: threading.Thread | None = None
        self.failed: str | None = None

    def _fork(self) -> None:
        self._stop()
        req_r, req_w = os.pipe()
        img_r, img_w = os.pipe()
        with warnings.catch_warnings():  # the child runs no Python thread of the parent's: fork is safe here
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:  # the mirror
            code = 0
            try:
                _close_all_but(req_r, img_w)
                _mirror(self.robot, req_r, img_w)
            except BaseException:
                code = 1
            finally:
                os._exit(code)
        os.close(req_r)
        os.close(img_w)
        self.pid, self.requests = pid, req_w
        self.bodies = bodies(self.robot.sim)
        self.reader = threading.Thread(target=self._read, args=(img_r,), name="lila-panda-mirror", daemon=True)
        self.reader.start()

    def _read(self, fd: int) -> None:
        while (head := _read_exact(fd, _HEAD.size)) is not None:
            payload = _read_exact(fd, _HEAD.unpack(head)[0])
            if payload is None:
                break
            h, w = struct.unpack("<II", payload[:8])
            with self.lock:
                self.latest, self.busy = np.frombuffer(payload, dtype=np.uint8, offset=8).reshape(h, w, 3), False
        with self.lock:
            self.busy = False
        try:
            os.close(fd)
        except OSError:
            pass

    def request(self, scale: float) -> bool:
        if self.failed:
            return False
        with self.lock:
            if self.busy:
                return False
            self.busy = True
        try:
            if self.pid is None or bodies(self.robot.sim) != self.bodies:
                self._fork()
                self.busy = True  # the old mirror's reader cleared it as it ended
            _send(self.requests, pickle.dumps((snapshot(self.robot.sim), float(scale))))
            return True
        except OSError as exc:  # the mirror died: no more frames, the session goes on
            self.failed = str(exc)
            self._stop()
            return False

    def take(self) -> np.ndarray | None:
        with self.lock:
            image, self.latest = self.latest, None
        return image

    def _stop(self) -> None:
        if self.pid is None:
            return
        try:
            os.close(self.requests)  # the mirror reads end-of-file and exits
        except OSError:
            pass
        if self.reader is not None:
            self.reader.join(1.0)
        try:
            done, _ = os.waitpid(self.pid, os.WNOHANG)
            if done == 0:
                os.kill(self.pid, signal.SIGKILL)
                os.waitpid(self.pid, 0)
        except (ChildProcessError, ProcessLookupError):
            pass
        self.pid = None

    def close(self) -> None:
        self._stop()
