"""Camera pictures of a session, for robots that can render: PNG frames while it runs, an episode GIF at the end."""
from __future__ import annotations

import logging
from pathlib import Path

log = logging.getLogger("lila.pictures")


class PictureRecorder:
    """Captures ``robot.render()`` every ``every_s`` of session time into ``folder/frames``."""

    def __init__(self, robot, folder: Path, every_s: float = 0.5, max_gif_frames: int = 120):  # type: ignore[no-untyped-def]
        self.robot, self.folder, self.every_s, self.max_gif = robot, folder, every_s, max_gif_frames
        self.frames: list[Path] = []
        self.next_t = 0.0
        self.failed = False

    def __call__(self, t: float) -> None:
        if self.failed or t + 1e-9 < self.next_t:
            return
        self.next_t = t + self.every_s
        try:
            from PIL import Image

            (self.folder / "frames").mkdir(exist_ok=True)
            path = self.folder / "frames" / f"frame-{len(self.frames):05d}.png"
            Image.fromarray(self.robot.render()).save(path)
            self.frames.append(path)
        except Exception as exc:  # pictures are a bonus: never stop a session for them
            self.failed = True
            log.warning("no pictures for this session: %s", exc)

    def finish(self) -> Path | None:
        if not self.frames:
            return None
        from PIL import Image

        step = max(1, len(self.frames) // self.max_gif)
        images = [Image.open(p) for p in self.frames[::step]]
        gif = self.folder / "episode.gif"
        images[0].save(gif, save_all=True, append_images=images[1:], duration=int(self.every_s * 1000 * step),
                       loop=0)
        return gif
