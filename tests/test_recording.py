"""Recordings: 640x480 by default, GIF always, MP4 with the video extra, written whole."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from tamp.sim.camera import CameraOptions, GifRecorder, check_recording


class _Still:
    """Stands in for render(): a frame whose brightness counts the calls."""

    def __init__(self, camera: CameraOptions) -> None:
        self.camera, self.calls = camera, 0

    def __call__(self, world, options) -> np.ndarray:
        self.calls += 1
        shape = (options.height, options.width, 3)
        return np.full(shape, (self.calls * 25) % 256, dtype=np.uint8)


def record(path: Path, monkeypatch, frames: int = 8, **camera) -> GifRecorder:
    import tamp.sim.camera as camera_module

    options = CameraOptions(**camera)
    monkeypatch.setattr(camera_module, "render", _Still(options))
    recorder = GifRecorder(path, camera=options)
    for k in range(frames):
        recorder(None, 0.25 * k)
    return recorder


def test_the_gif_is_640_by_480_unless_asked_and_plays_four_times_faster(tmp_path, monkeypatch):
    gif = record(tmp_path / "run.gif", monkeypatch).save()
    with Image.open(gif) as im:
        assert im.size == (640, 480) and im.n_frames == 8
        assert im.info["duration"] == pytest.approx(0.25 / 4 * 1000, abs=10)
    small = record(tmp_path / "small.gif", monkeypatch, width=320, height=240).save()
    with Image.open(small) as im:
        assert im.size == (320, 240)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.gif", "small.gif"]


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None,
                    reason="the video extra (imageio[ffmpeg]) is not installed")
def test_an_mp4_is_written_with_the_video_extra(tmp_path, monkeypatch):
    import imageio.v3 as iio

    check_recording(tmp_path / "run.mp4")
    mp4 = record(tmp_path / "run.mp4", monkeypatch).save()
    frames = iio.imread(mp4, plugin="FFMPEG")
    assert frames.shape[1:] == (480, 640, 3) and len(frames) == 8


def test_a_failed_write_leaves_nothing_behind(tmp_path, monkeypatch):
    recorder = record(tmp_path / "run.gif", monkeypatch)
    recorder.frames[3] = "not an image"
    with pytest.raises(Exception):  # noqa: B017 - whatever PIL raises, nothing may remain
        recorder.save()
    assert list(tmp_path.iterdir()) == []
