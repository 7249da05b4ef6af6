"""Pictures of a session, for robots that can render: captioned frames while it runs, the first and last as
``start.png`` and ``end.png``, an ``episode.gif``, and ``trajectory.png`` (the end effector's path, from above and
from the side, drawn from the session's own step records)."""
from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

log = logging.getLogger("lila.pictures")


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


def render(robot, scale: float):  # type: ignore[no-untyped-def]
    """``robot.render(scale=...)``, or ``robot.render()`` for a robot whose render takes no scale."""
    try:
        return robot.render(scale=scale)
    except TypeError:
        return robot.render()


def open_renderer(robot, what: str):  # type: ignore[no-untyped-def]
    """The robot's off-thread :class:`lila_core.Renderer`, or None (none, or it failed to start: ``what`` is
    then drawn on the loop's thread)."""
    try:
        return getattr(robot, "renderer", lambda: None)()
    except Exception as exc:
        log.warning("the robot's renderer failed to start (%s); drawing %s on the loop's thread", exc, what)
        return None


class PictureRecorder:
    """Captures ``robot.render()`` every ``every_s`` of session time into ``folder/frames``, captioned."""

    def __init__(self, robot, folder: Path, every_s: float = 1.0, max_gif_frames: int = 120,  # type: ignore[no-untyped-def]
                 loop=None, frame_scale: float = 0.5):  # type: ignore[no-untyped-def]
        self.robot, self.folder, self.every_s, self.max_gif = robot, folder, every_s, max_gif_frames
        self.frame_scale = frame_scale
        self.loop = loop
        self.frames: list[Path] = []
        self.next_t = 0.0
        self.failed = False
        self.renderer = None  # the robot's off-thread camera (RobotBackend.renderer), when it has one
        self.requested_t = 0.0

    def _lines(self, t: float) -> list[str]:
        loop = self.loop
        if loop is None:
            return [f"{t:5.1f} s"]
        said = f'"{loop.instruction}"' if loop.instruction else "no instruction yet"
        progress = "  ".join(f"{k} {'yes' if v else '-'}" for k, v in loop.achieved.items())
        return [f"{t:5.1f} s   {said}", progress or (loop.task or "")]

    def capture(self, t: float, name: str | None = None, scale: float | None = None, image=None) -> Path | None:  # type: ignore[no-untyped-def]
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
                self.frames.append(path)
            if t + 1e-9 >= self.next_t and self.renderer.request(self.frame_scale):
                self.next_t, self.requested_t = t + self.every_s, t
            return
        if t + 1e-9 < self.next_t:
            return
        self.next_t = t + self.every_s
        path = self.capture(t)
        if path is not None:
            self.frames.append(path)

    def stop(self) -> None:
        """Stop the robot's renderer, if one draws the frames (also when the session ended by an error)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def finish(self, t: float, ee: np.ndarray | None = None) -> Path | None:
        """Write end.png (the arm as the session left it), start.png, the GIF and the trajectory plot."""
        self.stop()
        if self.failed or not self.frames:
            return None
        from PIL import Image

        end = self.capture(t, "end.png", scale=1.0)
        step = max(1, len(self.frames) // self.max_gif)
        images = [Image.open(p) for p in self.frames[::step]]
        if end is not None:
            images.append(Image.open(end).resize(images[0].size))
        gif = self.folder / "episode.gif"
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(self.every_s * 1000 * step),
                       loop=0)
        if ee is not None and len(ee) > 1:
            trajectory(self.folder / "trajectory.png", ee)
        return gif


def trajectory(path: Path, ee: np.ndarray, size: int = 360) -> Path:
    """The end effector's path from above (x, y) and from the side (x, z), start green, end red."""
    from PIL import Image, ImageDraw

    ee = np.asarray(ee, dtype=float)
    img = Image.new("RGB", (2 * size + 30, size + 40), "white")
    draw = ImageDraw.Draw(img)
    for k, (a, b, title) in enumerate(((0, 1, "from above: x, y"), (0, 2, "from the side: x, z"))):
        x0 = 10 + k * (size + 10)
        pts = ee[:, [a, b]]
        lo, hi = pts.min(0) - 0.02, pts.max(0) + 0.02
        scale = (size - 20) / max(float(np.max(hi - lo)), 1e-6)
        px = [(x0 + 10 + (p[0] - lo[0]) * scale, 30 + size - 10 - (p[1] - lo[1]) * scale) for p in pts]
        draw.rectangle([x0, 30, x0 + size, 30 + size], outline=(160, 160, 160))
        draw.text((x0 + 4, 10), title, fill=(0, 0, 0))
        draw.line(px, fill=(40, 90, 200), width=2)
        for (cx, cy), colour in ((px[0], (30, 160, 60)), (px[-1], (210, 40, 40))):
            draw.ellipse([cx - 5, cy - 5, cx + 5, cy + 5], fill=colour)
    img.save(path)
    return path
