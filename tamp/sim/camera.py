"""Headless pictures of the world: pybullet's software renderer, and GIF or MP4 recordings.

GIF needs nothing beyond the base install. MP4 needs an ffmpeg backend for imageio: the
``video`` extra (``pip install -e '.[video]'``, i.e. ``imageio[ffmpeg]``);
:func:`check_recording` says so before an episode runs.
"""

from __future__ import annotations

import importlib.util
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tamp.outputs import write_atomically
from tamp.sim.world import World

_log = logging.getLogger(__name__)

RECORDING_FORMATS = (".gif", ".mp4")
#: Image sizes a recording accepts (px, each side).
MIN_SIDE_PX, MAX_SIDE_PX = 16, 4096
DEFAULT_SIZE_PX = (640, 480)


def check_recording(path: Path, size: tuple[int, int] = DEFAULT_SIZE_PX) -> None:
    """Check a recording's format, size and writer before any work.

    Raises
    ------
    ValueError
        A suffix other than ``.gif``/``.mp4``, an MP4 without an ffmpeg backend (the
        ``video`` extra), an odd MP4 side (H.264 needs even ones) or a size out of range.
    """
    suffix = path.suffix.lower()
    if suffix not in RECORDING_FORMATS:
        raise ValueError(f"--record {path}: unknown format {suffix or '(no suffix)'} "
                         f"(expected {', '.join(RECORDING_FORMATS)})")
    width, height = size
    if not (MIN_SIDE_PX <= width <= MAX_SIDE_PX and MIN_SIDE_PX <= height <= MAX_SIDE_PX):
        raise ValueError(f"--size {width} {height}: each side must be {MIN_SIDE_PX} to "
                         f"{MAX_SIDE_PX} px")
    if suffix == ".mp4":
        if importlib.util.find_spec("imageio_ffmpeg") is None:
            raise ValueError(f"--record {path}: MP4 needs an ffmpeg backend: pip install "
                             "'vfh-tamp[video]' (imageio[ffmpeg]), or record a .gif")
        if width % 2 or height % 2:
            raise ValueError(f"--size {width} {height}: MP4 needs even sides")


@dataclass(frozen=True)
class CameraOptions:
    """A fixed camera looking into the shelf from above the robot's left shoulder.

    Attributes
    ----------
    width, height : int
        Image size (px).
    target : tuple[float, float, float]
        Point looked at (m, world).
    distance : float
        Camera distance from ``target`` (m).
    yaw_deg, pitch_deg : float
        pybullet's debug-camera angles (deg).
    fov_deg : float
        Vertical field of view (deg).
    """

    width: int = DEFAULT_SIZE_PX[0]
    height: int = DEFAULT_SIZE_PX[1]
    target: tuple[float, float, float] = (0.30, 0.05, 0.08)
    distance: float = 1.3
    yaw_deg: float = -30.0
    pitch_deg: float = -25.0
    fov_deg: float = 50.0


def render(world: World, options: CameraOptions | None = None) -> np.ndarray:
    """An RGB image (height x width x 3, uint8) of the world from the camera."""
    o = options or CameraOptions()
    p, cid = world.p, world.client
    view = p.computeViewMatrixFromYawPitchRoll(o.target, o.distance, o.yaw_deg, o.pitch_deg,
                                               0.0, 2, physicsClientId=cid)
    projection = p.computeProjectionMatrixFOV(o.fov_deg, o.width / o.height, 0.05, 5.0,
                                              physicsClientId=cid)
    _, _, rgba, _, _ = p.getCameraImage(o.width, o.height, view, projection,
                                        renderer=p.ER_TINY_RENDERER, physicsClientId=cid)
    return np.asarray(rgba, dtype=np.uint8).reshape(o.height, o.width, 4)[:, :, :3]


@dataclass
class GifRecorder:
    """A frame hook (see :mod:`tamp.sim.control`) that collects frames and writes a recording.

    Frames are kept as 256-colour palette images (quantized as they come, a third of the
    memory of RGB: a 150 s episode at 640x480 holds about 600 frames, 180 MB), then written
    as a GIF, or streamed into an MP4.

    Attributes
    ----------
    path : Path
        Output file: ``.gif`` or ``.mp4`` (checked by :func:`check_recording`).
    camera : CameraOptions
    playback_speed : float
        How many times faster than simulated time the recording plays.
    frames : list of PIL.Image.Image
        Palette ("P" mode) frames.
    times : list of float
        Simulated time of each frame (s).
    """

    path: Path
    camera: CameraOptions = field(default_factory=CameraOptions)
    playback_speed: float = 4.0
    frames: list[Any] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def __call__(self, world: World, time_s: float) -> None:
        from PIL import Image

        rgb = render(world, self.camera)
        self.frames.append(Image.fromarray(rgb).quantize(256, method=Image.Quantize.FASTOCTREE))
        self.times.append(time_s)

    def save(self) -> Path:
        """Write the recording, whole or not at all.

        A GIF gives each frame its simulated interval divided by the speed-up; an MP4 plays
        at the constant rate of the median interval.
        """
        if not self.frames:
            raise ValueError("no frames recorded")
        gaps = np.diff(np.asarray(self.times + [self.times[-1] + 0.25]))
        if self.path.suffix.lower() == ".mp4":
            fps = float(np.clip(self.playback_speed / max(float(np.median(gaps)), 1e-3), 1, 60))
            write_atomically(self.path, lambda tmp: self._write_mp4(tmp, fps))
        else:
            durations_ms = np.clip(gaps / self.playback_speed * 1000.0, 20, 2000)
            durations = [int(round(d)) for d in durations_ms]
            write_atomically(self.path, lambda tmp: self.frames[0].save(
                tmp, format="GIF", save_all=True, append_images=self.frames[1:],
                duration=durations if len(durations) > 1 else durations[0], loop=0))
        _log.info("wrote %d frames to %s", len(self.frames), self.path)
        return self.path

    def _write_mp4(self, path: Path, fps: float) -> None:
        import imageio.v2 as iio2

        with iio2.get_writer(path, format="FFMPEG", fps=fps, macro_block_size=2) as writer:
            for frame in self.frames:  # one RGB frame at a time: memory stays at the palette's
                writer.append_data(np.asarray(frame.convert("RGB")))
