"""`matrol run --record FILE.mp4|.gif`: a video of a run, rendered offscreen.

A `Recorder` is one of the scheduler's tick hooks (beside the wrist camera's tracker,
the progress view, the CSV log). Every 1/fps seconds
of *simulated* time it renders one frame from a fixed scene camera, so the video plays
at the speed of the simulated robot whatever the render cost. Frame k shows the state
at t >= k / fps (frame 0 the state before the first tick), so a run of T seconds gives
floor(T fps) + 1 frames. (Should a tick span several frame periods, at a control rate
below fps, the mp4 repeats the frame and the GIF shows it that much longer.)

The scene camera is a MuJoCo free camera set here, not a camera of the scene model:
SCENE_CAMERA's lookat, distance, azimuth and elevation give a view from the robot's
right (the camera stands at -y, a little toward +x, and looks across) that shows the
arm, the cube table along -x and the drop shelf of the default scene, and the bench of
scene "placed" along +x, whole. Sites (the TCP marker) are hidden, as in the wrist
camera. On each frame: the simulated time and the statement running, as `file:line:
text` in its own file (cv2.putText), and with `inset=True` the wrist camera's picture
(backend.render_wrist_camera()) at a quarter of the frame's width in the top right
corner.

Output: .mp4 through cv2.VideoWriter (fourcc mp4v), streamed to disk frame by frame;
.gif through Pillow (optimize, loop=0), whose frames are held in memory until the end,
quantised to 256 colours (one byte a pixel), and capped at GIF_MAX_FRAMES. The scene
renderer is one mujoco.Renderer, separate from the wrist camera's, created when the
Recorder is and closed by `close()`, which also finishes the file; call it in a
`finally` and an error or an interrupt leaves a valid video of the run so far.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

SUFFIXES = (".mp4", ".gif")
DEFAULT_FPS = 25.0
DEFAULT_SIZE = (640, 480)
MAX_FPS = 100.0
GIF_MAX_FPS = 50.0
"""A GIF counts in hundredths of a second, and viewers slow down shorter delays."""
SIZE_RANGE = (16, 4096)
GIF_MAX_FRAMES = 1500
"""60 s at 25 fps; W x H bytes a frame in memory (460 MB at 640 x 480)."""
SCENE_CAMERA = {"lookat": (-0.05, 0.0, 0.55), "distance": 2.7, "azimuth": 95.0,
                "elevation": -24.0}  # fmt: skip
"""The free camera's placement: m and deg, MuJoCo's conventions (azimuth about +z from
+x, elevation negative looking down)."""
INSET_FRACTION = 0.25
"""The wrist camera's inset: this fraction of the frame's width, the camera's aspect."""
MARGIN = 8


class RecordError(ValueError):
    """A recording that cannot be made, in one line (the CLI's usage error)."""


def parse_size(text: str) -> tuple[int, int]:
    """'640x480' -> (640, 480); RecordError unless both are integers in SIZE_RANGE."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    lo, hi = SIZE_RANGE
    if not sep or size is None or not all(lo <= s <= hi for s in size):
        raise RecordError(f"--record-size needs WxH, each {lo} to {hi} pixels, got {text!r}")
    return size


def check_request(path: Path, fps: float, size: tuple[int, int], backend: str) -> None:
    """RecordError, in words, unless `path`, `fps` and `size` can be recorded on `backend`
    (before anything is built: the run has not started)."""
    if backend != "mujoco":
        raise RecordError(
            f"--record: the {backend} backend has no scene to film; "
            "record with --backend mujoco (the default)"
        )
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise RecordError(f"--record: {path} is neither .mp4 nor .gif")
    top = GIF_MAX_FPS if suffix == ".gif" else MAX_FPS
    if not 0.0 < fps <= top:
        raise RecordError(f"--record-fps must be above 0 and at most {top:g} for {suffix}")
    if suffix == ".mp4" and any(s % 2 for s in size):
        raise RecordError(f"--record-size {size[0]}x{size[1]}: mp4 needs an even width and height")
    if not path.parent.is_dir():
        raise RecordError(f"--record: no directory {path.parent} to write {path.name} in")


class Recorder:
    """Films `run` (on a MujocoBackend) to `path` from the moment it is made until
    `close()`; `frames` counts the frames in the file so far."""

    def __init__(
        self,
        run,
        path: Path,
        fps: float = DEFAULT_FPS,
        size: tuple[int, int] = DEFAULT_SIZE,
        inset: bool = False,
    ) -> None:
        import mujoco

        from matrol.robots.backend import MujocoScene, WristCamera

        path = Path(path)
        check_request(path, fps, size, run.backend.name)
        if not isinstance(run.backend, MujocoScene) or (
            inset and not isinstance(run.backend, WristCamera)
        ):
            raise RecordError(f"--record: the {run.backend.name} backend has no scene to film")
        self.path = path
        self.fps = float(fps)
        self.frames = 0
        self.capped = False
        self._run = run
        self._backend = backend = run.backend
        self._gif = path.suffix.lower() == ".gif"
        self._closed = False
        w, h = size
        m = backend.mj_model
        # The offscreen buffer bounds every renderer of the model: widen it if need be.
        m.vis.global_.offwidth = max(int(m.vis.global_.offwidth), w)
        m.vis.global_.offheight = max(int(m.vis.global_.offheight), h)
        try:
            self._renderer = mujoco.Renderer(m, h, w)
        except Exception as exc:  # noqa: BLE001 - GL setup failures come in many types
            raise RecordError(
                f"--record: cannot render offscreen ({type(exc).__name__}: {exc}); "
                "on a machine without a display, set MUJOCO_GL=egl"
            ) from None
        self._camera = mujoco.MjvCamera()
        self._camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self._camera.lookat[:] = SCENE_CAMERA["lookat"]
        self._camera.distance = SCENE_CAMERA["distance"]
        self._camera.azimuth = SCENE_CAMERA["azimuth"]
        self._camera.elevation = SCENE_CAMERA["elevation"]
        self._option = mujoco.MjvOption()
        self._option.sitegroup[:] = 0
        self._rgb = np.empty((h, w, 3), np.uint8)
        self._bgr = np.empty((h, w, 3), np.uint8)
        self._inset = None
        if inset:
            cw, ch = backend.camera_size
            iw = max(2, round(w * INSET_FRACTION))
            self._inset = (iw, max(2, round(iw * ch / cw)))
            self._wrist = np.empty((ch, cw, 3), np.uint8)
        self._font_scale = max(0.35, 0.5 * h / 480)
        self._thickness = max(1, round(h / 480))
        self._writer = None
        self._gif_frames: list = []
        self._gif_durations: list[float] = []
        self._gif_file = None
        try:
            if self._gif:
                self._gif_file = open(path, "wb")  # noqa: SIM115 - closed by close()
            else:
                import cv2

                fourcc = cv2.VideoWriter_fourcc(*"mp4v")
                self._writer = cv2.VideoWriter(str(path), fourcc, self.fps, (w, h))
                if not self._writer.isOpened():
                    raise RecordError(
                        f"--record: cannot write {path}: OpenCV's VideoWriter (mp4v) did "
                        "not open it (is the file writable, and OpenCV built with FFmpeg?)"
                    )
        except OSError as exc:
            self._renderer.close()
            raise RecordError(f"--record: cannot write {path}: {exc.strerror or exc}") from None
        except RecordError:
            self._renderer.close()
            raise
        self._next = 0  # index of the next frame due
        self._add_frames()  # frame 0: the state before the first tick
        run.scheduler.add_hook(self.after_tick)

    # --- the hook ------------------------------------------------------------------------

    def after_tick(self, state) -> None:
        if not self._closed and self._backend.time * self.fps >= self._next - 1e-6:
            self._add_frames()

    def _add_frames(self) -> None:
        """Render now, for every frame time up to the present: an mp4 repeats the frame,
        a GIF shows it that much longer."""
        due = math.floor(self._backend.time * self.fps + 1e-6) + 1 - self._next
        self._next += due
        if self._gif and self.frames >= GIF_MAX_FRAMES:
            self._cap()
            return
        frame = self._render()
        if self._gif:
            from PIL import Image

            image = Image.fromarray(frame).quantize(256, method=Image.Quantize.FASTOCTREE)
            self._gif_frames.append(image)
            self._gif_durations.append(due * 1000.0 / self.fps)
            self.frames += 1
        else:
            for _ in range(due):
                self._writer.write(frame)
            self.frames += due

    def _cap(self) -> None:
        self.capped = True
        self._closed = True
        print(
            f"matrol run: --record: a GIF holds at most {GIF_MAX_FRAMES} frames "
            f"({GIF_MAX_FRAMES / self.fps:g} s at {self.fps:g} fps); {self.path} ends at "
            f"t = {self._backend.time:.2f} s: record to .mp4 for the whole run",
            file=sys.stderr,
        )

    # --- a frame -------------------------------------------------------------------------

    def _render(self) -> NDArray[np.uint8]:
        import cv2

        b = self._backend
        self._renderer.update_scene(b.mj_data, self._camera, self._option)
        rgb = self._renderer.render(out=self._rgb)
        h, w = rgb.shape[:2]
        if self._inset is not None:
            iw, ih = self._inset
            small = cv2.resize(b.render_wrist_camera(out=self._wrist), (iw, ih),
                               interpolation=cv2.INTER_AREA)  # fmt: skip
            x0, y0 = w - iw - MARGIN, MARGIN
            cv2.rectangle(rgb, (x0 - 1, y0 - 1), (x0 + iw, y0 + ih), (255, 255, 255), 1)
            rgb[y0 : y0 + ih, x0 : x0 + iw] = small
        out = rgb if self._gif else cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR, dst=self._bgr)
        self._text(out, f"t = {b.time:.2f} s", MARGIN, MARGIN + round(14 * h / 480))
        line_height = round(18 * h / 480)
        for k, text in enumerate(reversed(self.captions())):  # robot 1's line on top
            self._text(out, text, MARGIN, h - MARGIN - k * line_height)
        return out

    def captions(self) -> list[str]:
        """The statement each program is running, `file:line: text` in its own file
        ("" before its first), one line per robot; with several, each prefixed "robot N"."""
        robots = self._run.robots
        lines = []
        for robot in robots:
            span = robot.interpreter.span
            text = f"{span.path}:{span.line}: {robot.program.line_text(span)}" if span.line else ""
            if text and len(robots) > 1:
                text = f"robot {robot.index} {text}"
            lines.append(text)
        return lines

    def _text(self, img: NDArray[np.uint8], text: str, x: int, y: int) -> None:
        import cv2

        if not text:
            return
        font, s, t = cv2.FONT_HERSHEY_SIMPLEX, self._font_scale, self._thickness
        # The black outline is the text itself drawn around the white, at the same
        # thickness: OpenCV 5 sets wider glyphs for a thicker stroke (7 letters at scale
        # 0.5: 53 px at thickness 1, 55 at 3), so a thick black pass ran out beyond the
        # white one on a long caption.
        for dx, dy in ((-1, -1), (1, -1), (-1, 1), (1, 1)):
            cv2.putText(img, text, (x + dx * t, y + dy * t), font, s, (0, 0, 0), t, cv2.LINE_AA)
        cv2.putText(img, text, (x, y), font, s, (255, 255, 255), t, cv2.LINE_AA)

    # --- the end -------------------------------------------------------------------------

    def close(self) -> None:
        """Finish the file and free the renderer (again: nothing)."""
        if self._renderer is None:
            return
        self._closed = True
        self._renderer.close()
        self._renderer = None
        if self._writer is not None:
            self._writer.release()
        if self._gif_file is not None:
            try:
                self._save_gif()
            finally:
                self._gif_file.close()
                self._gif_frames = []

    def _save_gif(self) -> None:
        images = self._gif_frames
        # Pillow would merge a frame identical to the one before it into that one's
        # duration; the overlay's clock, which differs from frame to frame, prevents it.
        images[0].save(self._gif_file, format="GIF", save_all=True,
                       append_images=images[1:], duration=self._gif_durations, loop=0,
                       optimize=True)  # fmt: skip
