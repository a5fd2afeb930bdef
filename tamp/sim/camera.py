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

import numpy as np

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

    Attributes
    ----------
    path : Path
        Output file: ``.gif`` or ``.mp4`` (checked by :func:`check_recording`).
    camera : CameraOptions
    playback_speed : float
        How many times faster than simulated time the GIF plays.
    frames : list of ndarray
    """

    path: Path
    camera: CameraOptions = field(default_factory=CameraOptions)
    playback_speed: float = 4.0
    frames: list[np.ndarray] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def __call__(self, world: World, time_s: float) -> None:
        self.frames.append(render(world, self.camera))
        self.times.append(time_s)

    def save(self) -> Path:
        """Write the recording, whole or not at all.

        A GIF gives each frame its simulated interval divided by the speed-up; an MP4 plays
        at the constant rate of the median interval.
        """
        import imageio.v3 as iio

        from tamp.outputs import write_atomically

        if not self.frames:
            raise ValueError("no frames recorded")
        gaps = np.diff(np.asarray(self.times + [self.times[-1] + 0.25]))
        frames = np.stack(self.frames)
        if self.path.suffix.lower() == ".mp4":
            fps = float(np.clip(self.playback_speed / max(float(np.median(gaps)), 1e-3), 1, 60))
            write_atomically(self.path, lambda tmp: iio.imwrite(
                tmp, frames, plugin="FFMPEG", fps=fps, macro_block_size=2))
        else:
            durations_ms = np.clip(gaps / self.playback_speed * 1000.0, 20, 2000).tolist()
            duration = durations_ms if len(durations_ms) > 1 else durations_ms[0]
            write_atomically(self.path, lambda tmp: iio.imwrite(
                tmp, frames, extension=".gif", duration=duration, loop=0))
        _log.info("wrote %d frames to %s", len(self.frames), self.path)
        return self.path
