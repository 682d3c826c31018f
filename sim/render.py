"""Offscreen recording of a world: PNG frames, an animated GIF, or an mp4 through ffmpeg.

Rendering needs an OpenGL backend; on a machine without a display set ``MUJOCO_GL=osmesa``
(Debian package ``libosmesa6``), which :func:`ensure_gl_backend` does when no display exists.
OSMesa renders a 960x540 frame in well under a second on this CPU, so frames are taken at
``fps`` of sim time (10 by default), not every control period. The camera is close enough that a
single 5 mm particle, and one on the table, is a few pixels wide.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np


def ensure_gl_backend() -> None:
    """Pick OSMesa when no display is available and no backend was chosen.

    Must run before ``mujoco`` is first imported (it reads ``MUJOCO_GL`` at import time).
    """
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["MUJOCO_GL"] = "osmesa"
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


class Recorder:
    """Collects frames of a world and writes them to ``path`` on :meth:`close`.

    ``path`` ending in ``.mp4`` pipes frames to ``ffmpeg`` (must be on PATH), ``.gif`` writes an
    animated GIF with Pillow, anything else is a directory of ``frame_00000.png`` files.
    """

    def __init__(self, world, path: str, fps: float = 10.0, size: tuple[int, int] = (960, 540)):
        ensure_gl_backend()
        import mujoco

        vis = world.model.vis.global_  # the offscreen buffer must hold a frame of that size
        vis.offwidth, vis.offheight = max(vis.offwidth, size[0]), max(vis.offheight, size[1])
        self.world, self.path, self.fps = world, Path(path), fps
        self.kind = {".mp4": "mp4", ".gif": "gif"}.get(self.path.suffix.lower(), "png")
        if self.kind == "mp4" and shutil.which("ffmpeg") is None:
            raise RuntimeError("recording mp4 needs ffmpeg on PATH; use a .gif or a directory")
        self.renderer = mujoco.Renderer(world.model, size[1], size[0])
        self.camera = mujoco.MjvCamera()
        self._aim()
        self.frames: list = []  # GIF: palette images (PIL)
        self.count = 0
        self.next_t = 0.0
        self._ffmpeg = None
        if self.kind == "png":
            self.path.mkdir(parents=True, exist_ok=True)
        elif self.kind == "mp4":
            w, h = size
            self._ffmpeg = subprocess.Popen(
                [
                    "ffmpeg",
                    "-y",
                    "-loglevel",
                    "error",
                    "-f",
                    "rawvideo",
                    "-pix_fmt",
                    "rgb24",
                    "-s",
                    f"{w}x{h}",
                    "-r",
                    str(fps),
                    "-i",
                    "-",
                    "-pix_fmt",
                    "yuv420p",
                    str(self.path),
                ],
                stdin=subprocess.PIPE,
            )

    def _aim(self) -> None:
        """Look at the source and destination from the front-left, above the table, close."""
        roles = self.world.info.roles
        pts = [self.world.container_pose(roles["destination"])[0]]
        src = roles.get("source")
        if src in self.world.info.containers:
            pts.append(self.world.container_pose(src)[0])
        centre = np.mean(pts, axis=0)
        self.camera.lookat[:] = centre + np.array([0.0, 0.0, 0.02])
        self.camera.distance = 0.7 + 0.6 * float(np.ptp(np.array(pts)[:, 1]))
        self.camera.azimuth = 200.0
        self.camera.elevation = -30.0

    def maybe_capture(self) -> None:
        """Take a frame if the world's time has reached the next frame time."""
        if self.world.time + 1e-9 < self.next_t:
            return
        self.next_t += 1.0 / self.fps
        self.renderer.update_scene(self.world.data, self.camera)
        img = self.renderer.render()
        self.count += 1
        if self.kind == "png":
            from PIL import Image

            Image.fromarray(img).save(self.path / f"frame_{self.count - 1:05d}.png")
        elif self.kind == "gif":  # kept as palette images: a third of the memory of RGB
            from PIL import Image

            self.frames.append(
                Image.fromarray(img).quantize(colors=255, method=Image.Quantize.MEDIANCUT)
            )
        else:
            assert self._ffmpeg is not None and self._ffmpeg.stdin is not None
            self._ffmpeg.stdin.write(img.tobytes())

    def close(self) -> None:
        """Finish the file and free the GL context."""
        if self.kind == "gif" and self.frames:
            images = self.frames
            images[0].save(
                self.path,
                save_all=True,
                append_images=images[1:],
                duration=int(1000 / self.fps),
                loop=0,
            )
        if self._ffmpeg is not None and self._ffmpeg.stdin is not None:
            self._ffmpeg.stdin.close()
            self._ffmpeg.wait(timeout=60)
        self.renderer.close()
