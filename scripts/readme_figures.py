"""Regenerate the README's figures (docs/images/) from a real episode of ``tamp demo``.

Runs the demo exactly as a newcomer would (``tamp demo``: the bundled scene, ``vfh``, the count
budget, so the episode is the same on any machine), in a process of its own and into a
temporary folder, then writes:

- ``docs/images/demo.gif``: the demo's recording, every ``--every``-th frame kept (each kept
  frame shows for the time of the frames it stands for, so the animation plays at the demo's
  own speed), at ``--size`` pixels;
- ``docs/images/plan.png``: the demo's top-down figure, scaled to ``--plan-width`` pixels.

    python scripts/readme_figures.py                 # physics, as `tamp demo` (about a minute)
    python scripts/readme_figures.py --kinematic     # faster; pushes still step physics

The demo's own output lines are printed, so the README's caption can be checked against them.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
IMAGES = ROOT / "docs" / "images"


def _frames(gif: Path) -> tuple[list[Image.Image], list[int]]:
    """The GIF's frames (RGB) and their durations (ms)."""
    frames, durations = [], []
    with Image.open(gif) as image:
        for index in range(image.n_frames):
            image.seek(index)
            frames.append(image.convert("RGB"))
            durations.append(int(image.info.get("duration", 100)))
    return frames, durations


def shrink_gif(source: Path, target: Path, every: int) -> int:
    """Keep every ``every``-th frame of ``source``; return the frame count written."""
    frames, durations = _frames(source)
    kept, kept_ms = [], []
    for start in range(0, len(frames), every):
        kept.append(frames[min(start + every, len(frames)) - 1])  # the group's last: the end shows
        kept_ms.append(sum(durations[start:start + every]))
    kept_ms[-1] += 1500  # linger on the last frame: the target is out
    palette = [f.quantize(128, method=Image.Quantize.MEDIANCUT) for f in kept]
    target.parent.mkdir(parents=True, exist_ok=True)
    palette[0].save(target, format="GIF", save_all=True, append_images=palette[1:],
                    duration=kept_ms, loop=0, optimize=True)
    with Image.open(target) as written:  # PIL merges identical neighbours: count what is there
        return written.n_frames


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, nargs=2, default=(480, 360), metavar=("W", "H"),
                        help="GIF size in pixels (default 480 360)")
    parser.add_argument("--every", type=int, default=2,
                        help="keep every k-th frame of the demo's GIF (default 2)")
    parser.add_argument("--plan-width", type=int, default=1200,
                        help="width of docs/images/plan.png in pixels (default 1200)")
    parser.add_argument("--kinematic", action="store_true", help="run the demo with --kinematic")
    parser.add_argument("--out", type=Path, default=IMAGES, help="folder (default docs/images)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="readme-figures-") as scratch:
        demo = Path(scratch) / "demo"
        # the CLI of this checkout, as `tamp demo` (python -m tamp.cli is the same entry point)
        command = [sys.executable, "-m", "tamp.cli", "demo", "--out", str(demo),
                   "--size", *map(str, args.size)]
        if args.kinematic:
            command.append("--kinematic")
        print("$ tamp", " ".join(command[3:]), flush=True)
        done = subprocess.run(command, cwd=ROOT)
        if done.returncode != 0:
            print(f"tamp demo exited {done.returncode}; figures not written", file=sys.stderr)
            return done.returncode

        args.out.mkdir(parents=True, exist_ok=True)
        gif = args.out / "demo.gif"
        count = shrink_gif(demo / "episode.gif", gif, args.every)

        plan = args.out / "plan.png"
        with Image.open(demo / "plan.png") as figure:
            height = round(figure.height * args.plan_width / figure.width)
            figure.convert("RGB").resize((args.plan_width, height), Image.Resampling.LANCZOS) \
                .quantize(256).save(plan, optimize=True)

    for path, what in ((gif, f"{count} frames, {args.size[0]}x{args.size[1]}"),
                       (plan, f"{args.plan_width} px wide")):
        print(f"wrote {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"{path.stat().st_size / 1024:.0f} KB ({what})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
