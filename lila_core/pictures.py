"""Pictures of a session, for robots that can render: captioned frames while it runs, the first and last as
``start.png`` and ``end.png``, an ``episode.gif``, and ``trajectory.png`` (the end effector's path, from above and
from the side, drawn from the session's own step records)."""
from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import numpy as np

from .observer import Observer
from .robot import Renderer, RobotBackend

log = logging.getLogger("lila.pictures")
#: beside the frames: one line per frame, its file name and session time
TIMES = "times.jsonl"


def frame_times(folder: Path, every_s: float = 1.0) -> list[tuple[Path, float]]:
    """A session folder's camera frames with their session times: from ``frames/times.jsonl``, or (a folder
    written before it existed) frame k at k × ``every_s``."""
    frames = sorted((Path(folder) / "frames").glob("frame-*.png"))
    times = Path(folder) / "frames" / TIMES
    if times.is_file():
        at = {}
        for line in times.read_text().splitlines():
            try:
                row = json.loads(line)
                at[str(row["frame"])] = float(row["t"])
            except (ValueError, KeyError, TypeError):
                continue
        return [(f, at[f.name]) for f in frames if f.name in at]
    return [(f, k * every_s) for k, f in enumerate(frames)]


def caption(image, lines: list[str]):  # type: ignore[no-untyped-def]
    """The frame with a dark band of text along its top (time, instruction, subtask progress)."""
    from PIL import Image, ImageDraw

    img = Image.fromarray(image) if not isinstance(image, Image.Image) else image
    draw = ImageDraw.Draw(img)
    size = max(12, img.height // 32)
    try:
        from PIL import ImageFont

        font = ImageFont.load_default(size=size)
    except (TypeError, OSError):  # Pillow < 10.1 has one bitmap font size
        from PIL import ImageFont

        font = ImageFont.load_default()
    band = (size + 6) * len(lines) + 6
    draw.rectangle([0, 0, img.width, band], fill=(20, 20, 28))
    for i, text in enumerate(lines):
        draw.text((8, 4 + i * (size + 6)), text, fill=(255, 255, 255), font=font)
    return img


def render(robot: RobotBackend, scale: float) -> np.ndarray | None:
    """``robot.render(scale=...)``, or ``robot.render()`` for a robot whose render takes no scale."""
    if robot.render is None:
        return None
    try:
        return robot.render(scale=scale)
    except TypeError:
        return robot.render()


def open_renderer(robot: RobotBackend, what: str) -> Renderer | None:
    """The robot's off-thread :class:`lila_core.Renderer`, or None (none, or it failed to start: ``what`` is
    then drawn on the loop's thread)."""
    try:
        return robot.renderer()
    except Exception as exc:
        log.warning("the robot's renderer failed to start (%s); drawing %s on the loop's thread", exc, what)
        return None


class PictureRecorder(Observer):
    """Captures ``robot.render()`` every ``every_s`` of session time into ``folder/frames``, captioned."""

    def __init__(self, robot: RobotBackend, folder: Path, every_s: float = 1.0, max_gif_frames: int = 120,
                 loop: Any = None, frame_scale: float = 0.5) -> None:
        self.robot, self.folder, self.every_s, self.max_gif = robot, folder, every_s, max_gif_frames
        self.frame_scale = frame_scale
        self.loop = loop
        self.frames: list[Path] = []
        self.next_t = 0.0
        self.failed = False
        self.renderer: Renderer | None = None  # the robot's off-thread camera (RobotBackend.renderer), when it has one
        self.requested_t = 0.0

    def _lines(self, t: float) -> list[str]:
        loop = self.loop
        if loop is None:
            return [f"{t:5.1f} s"]
        if loop.instruction:
            said = f'   "{loop.instruction}"'
        else:  # a session that reads no instruction is given its task (the second line)
            said = "   no instruction yet" if loop.grounding is not None else ""
        progress = "  ".join(f"{k} {'yes' if v else '-'}" for k, v in loop.achieved.items())
        return [f"{t:5.1f} s{said}", progress or (loop.task or "")]

    def capture(self, t: float, name: str | None = None, scale: float | None = None,
                image: np.ndarray | None = None) -> Path | None:
        """A captioned frame; the frames of the running session are rendered at ``frame_scale`` so a capture
        fits in the slack of a control period, start.png and end.png at full size."""
        try:
            (self.folder / "frames").mkdir(exist_ok=True)
            path = self.folder / (name or f"frames/frame-{len(self.frames):05d}.png")
            if image is None:
                image = render(self.robot, self.frame_scale if scale is None else scale)
            caption(image, self._lines(t)).save(path)
            return path
        except Exception as exc:  # pictures are a bonus: never stop a session for them
            self.failed = True
            log.warning("no pictures for this session: %s", exc)
            return None

    def begin(self) -> None:
        """start.png, full size, once the scene is laid out and before the control schedule starts; then the
        robot's off-thread renderer, if it has one, draws the frames while the session runs."""
        self.capture(0.0, "start.png", scale=1.0)
        if self.loop is not None and not self.loop.options.fast and not self.failed:
            self.renderer = open_renderer(self.robot, "pictures")
            if self.renderer is not None and self.renderer.request(self.frame_scale):  # starts it now
                self.next_t = self.every_s

    def __call__(self, t: float) -> None:
        if self.failed:
            return
        if self.renderer is not None:
            image = self.renderer.take()
            if image is not None and (path := self.capture(self.requested_t, image=image)) is not None:
                self._taken(path, self.requested_t)
            if t + 1e-9 >= self.next_t and self.renderer.request(self.frame_scale):
                self.next_t, self.requested_t = t + self.every_s, t
            return
        if t + 1e-9 < self.next_t:
            return
        self.next_t = t + self.every_s
        path = self.capture(t)
        if path is not None:
            self._taken(path, t)

    def _taken(self, path: Path, t: float) -> None:
        """A frame of the running session, and when it was drawn (``frames/times.jsonl``: the session time of
        each frame, which a real-time session's renderer does not keep to ``every_s``)."""
        self.frames.append(path)
        with open(self.folder / "frames" / TIMES, "a") as out:
            out.write(json.dumps({"frame": path.name, "t": round(float(t), 4)}) + "\n")

    def stop(self) -> None:
        """Stop the robot's renderer, if one draws the frames (also when the session ended by an error)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def finish(self, t: float, ee: np.ndarray | list[Any] | None = None,
               marks: dict[str, Any] | None = None) -> Path | None:
        """Write end.png (the arm as the session left it), start.png, the GIF and the trajectory plot
        (``marks``: :func:`trajectory`'s objects, target and held)."""
        self.stop()
        if self.failed or not self.frames:
            return None
        from PIL import Image

        end = self.capture(t, "end.png", scale=1.0)
        step = max(1, len(self.frames) // self.max_gif)
        images: list[Image.Image] = [Image.open(p) for p in self.frames[::step]]
        if end is not None:
            images.append(Image.open(end).resize(images[0].size))
        gif = self.folder / "episode.gif"
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(self.every_s * 1000 * step),
                       loop=0)
        if ee is not None and len(ee) > 1:
            trajectory(self.folder / "trajectory.png", ee, **(marks or {}))
        return gif


def trajectory(path: Path, ee: np.ndarray | list[Any], objects: dict[str, tuple[float, float, float]] | None = None,
               target: str | None = None, held: str | None = None) -> Path:
    """The end effector's path from above (x, y) and from the side (x, z), in metres on one scale, its start
    and end labelled; ``objects`` (name: position where the session left it) marked, the task's object
    (``held``) and ``target`` named as such."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    ee = np.asarray(ee, dtype=float)[:, :3]
    objects = objects or {}
    fig = Figure(figsize=(9.0, 4.4))
    FigureCanvasAgg(fig)  # drawn off-screen, whatever backend the process uses
    axes = fig.subplots(1, 2)
    marks = np.asarray([p for p in objects.values()], dtype=float).reshape(-1, 3)
    every = np.concatenate([ee, marks]) if len(marks) else ee
    span = float(np.max(np.ptp(every, axis=0))) / 2 + 0.05  # one scale for both views
    for ax, (a, b), title in zip(axes, ((0, 1), (0, 2)), ("from above", "from the side")):
        centre = (every[:, [a, b]].min(0) + every[:, [a, b]].max(0)) / 2
        ax.plot(ee[:, a], ee[:, b], color="#2a5ac8", lw=1.6, label="the hand's path")
        ax.plot(*ee[0, [a, b]], "o", color="#1e9e3c", ms=9, label="start")
        ax.plot(*ee[-1, [a, b]], "s", color="#d22828", ms=9, label="end")
        for name, position in objects.items():
            role = " (target)" if name == target else " (to move)" if name == held else ""
            style = dict(marker="*", ms=15, mec="k", color="#ffb000") if name == target else \
                dict(marker="D", ms=8, mec="k", color="#9b59b6") if name == held else \
                dict(marker="o", ms=6, mec="#555", color="#dddddd")
            ax.plot(position[a], position[b], linestyle="none", **style)
            ax.annotate(name + role, (position[a], position[b]), textcoords="offset points", xytext=(6, 5),
                        fontsize=8)
        ax.set_xlim(centre[0] - span, centre[0] + span)
        ax.set_ylim(centre[1] - span, centre[1] + span)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m, away from the robot's base)")
        ax.set_ylabel("y (m, to the robot's left)" if b == 1 else "z (m, up)")
        ax.set_title(title)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle("The end effector's path in this session", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path
