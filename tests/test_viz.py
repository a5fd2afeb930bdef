"""Specifications of the top-down figure: files are written headless, in the format asked for,
with the parts the paper's Fig. 6 shows."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from tamp.scenario import load_scene
from tamp.scene import Scene
from tamp.task.geometry import Layout, obstacle_intervals, wall_window
from tamp.task.plan import Decision, Histogram, Plan
from tamp.viz import draw_plan
from tamp.viz.topdown import sector_counts

SCENES_DIR = Path(__file__).resolve().parent.parent / "scenes"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def scene(name: str) -> Scene:
    return load_scene(SCENES_DIR / f"{name}.json")


def hand_plan(target_scene: Scene, relocated: tuple[str, ...], *,
              with_histogram: bool = True) -> Plan:
    """A plan built by hand: ``relocated`` leave straight out, then the target at theta = 5."""
    half = target_scene.robot.approach_half_angle_deg
    sectors = np.arange(-half, half) + 0.5
    magnitude = np.where(np.abs(sectors) > 30.0, 1000.0, np.abs(sectors) % 4.0)
    histogram = Histogram(sectors_deg=sectors, magnitude=magnitude, closed_value=1000.0)
    decisions = [Decision(object=o, approach_deg=270.0, theta_deg=0.0) for o in relocated]
    decisions.append(Decision(object=target_scene.target, approach_deg=275.0, theta_deg=5.0,
                              histogram=histogram if with_histogram else None))
    return Plan(method="hand", target=target_scene.target, decisions=tuple(decisions))


def draw_svg_with_text(*args: object, **kwargs: object) -> str:
    """Draw an SVG with its labels kept as <text> elements rather than glyph paths."""
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        path = draw_plan(*args, **kwargs)  # type: ignore[arg-type]
    return path.read_text()


# ------------------------------------------------------------------ files
def test_figure_without_a_plan_is_a_non_empty_png(tmp_path: Path) -> None:
    path = draw_plan(scene("default"), None, tmp_path / "scene.png")
    data = path.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 10_000


def test_figure_with_a_hand_built_plan_is_a_non_empty_png(tmp_path: Path) -> None:
    s = scene("default")
    path = draw_plan(s, hand_plan(s, ("o0", "o1")), tmp_path / "plan.png", title="hand plan")
    assert path == tmp_path / "plan.png"
    assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_svg_suffix_writes_an_svg(tmp_path: Path) -> None:
    path = draw_plan(scene("fig6b-free-area2"), None, tmp_path / "fig.svg")
    assert "<svg" in path.read_text()[:2000]


def test_missing_parent_directories_are_created(tmp_path: Path) -> None:
    path = draw_plan(scene("single"), None, tmp_path / "a" / "b" / "fig.png")
    assert path.stat().st_size > 0


def test_unknown_suffix_is_rejected_before_drawing(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"suffix must be one of \.png, \.svg, \.pdf"):
        draw_plan(scene("single"), None, tmp_path / "fig.jpeg")
    assert not (tmp_path / "fig.jpeg").exists()


@pytest.mark.parametrize("name", sorted(p.stem for p in SCENES_DIR.glob("*.json")))
def test_every_bundled_scene_can_be_drawn(name: str, tmp_path: Path) -> None:
    path = draw_plan(scene(name), None, tmp_path / f"{name}.png")
    assert path.read_bytes().startswith(PNG_SIGNATURE)


def test_drawing_needs_no_display_and_the_task_layer_never_loads_matplotlib(
        tmp_path: Path) -> None:
    script = (
        "import sys\n"
        "import tamp.generator, tamp.task.geometry, tamp.task.sweep, tamp.viz\n"
        "assert 'matplotlib' not in sys.modules, 'imported eagerly'\n"
        "from tamp.scenario import load_scene\n"
        f"scene = load_scene({str(SCENES_DIR / 'default.json')!r})\n"
        f"tamp.viz.draw_plan(scene, None, {str(tmp_path / 'headless.png')!r})\n"
    )
    env = {k: v for k, v in os.environ.items()
           if k not in ("DISPLAY", "WAYLAND_DISPLAY", "MPLBACKEND")}
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "headless.png").read_bytes().startswith(PNG_SIGNATURE)


# -------------------------------------------------------------- contents
def test_relocated_obstacles_show_their_order_instead_of_their_id(tmp_path: Path) -> None:
    s = scene("default")
    text = draw_svg_with_text(s, hand_plan(s, ("o0", "o1")), tmp_path / "plan.svg")
    assert ">o0<" not in text and ">o1<" not in text
    assert all(f">o{k}<" in text for k in range(2, 10))


def test_default_title_names_scene_method_and_relocation_count(tmp_path: Path) -> None:
    s = scene("default")
    text = draw_svg_with_text(s, hand_plan(s, ("o0", "o1")), tmp_path / "plan.svg")
    assert "default: hand - 2 relocations" in text


def test_infeasible_plan_title_gives_the_reason(tmp_path: Path) -> None:
    s = scene("trapped-by-walls")
    plan = Plan(method="hand", target=s.target, decisions=(), feasible=False,
                reason="the walls trap t")
    text = draw_svg_with_text(s, plan, tmp_path / "trapped.svg")
    assert "infeasible (the walls trap t)" in text


def test_histogram_comes_from_the_plan_when_it_has_one(tmp_path: Path) -> None:
    s = scene("default")
    text = draw_svg_with_text(s, hand_plan(s, ("o0",)), tmp_path / "plan.svg")
    assert "vector magnitude" in text and "hand's histogram" in text
    assert "approach (plan)" in text


def test_gaussian_histogram_is_labelled_a_density(tmp_path: Path) -> None:
    s = scene("default")
    plan = hand_plan(s, ("o0",))
    gaussian = Plan(method="gaussian", target=plan.target, decisions=plan.decisions)
    assert "obstacle density" in draw_svg_with_text(s, gaussian, tmp_path / "g.svg")


def test_histogram_falls_back_to_exact_counts_without_a_plan_histogram(tmp_path: Path) -> None:
    s = scene("default")
    text = draw_svg_with_text(s, hand_plan(s, ("o0",), with_histogram=False),
                              tmp_path / "plan.svg")
    assert "blocking obstacles per sector" in text


def test_blocked_target_without_plan_shows_its_least_blocked_direction(tmp_path: Path) -> None:
    text = draw_svg_with_text(scene("fig6a-no-free-direction"), None, tmp_path / "a.svg")
    assert "fewest blockers (" in text and "free (exact)" not in text


def test_accessible_target_without_plan_shows_its_exact_free_gap(tmp_path: Path) -> None:
    text = draw_svg_with_text(scene("fig6b-free-area2"), None, tmp_path / "b.svg")
    assert "free (exact)" in text and "free approach (exact)" in text


def test_wall_closed_sectors_are_marked(tmp_path: Path) -> None:
    text = draw_svg_with_text(scene("default"), None, tmp_path / "c.svg")
    assert "closed (walls), capped" in text


# ------------------------------------------------------ sector counting
@pytest.mark.parametrize("name", ["default", "fig6a-no-free-direction", "fig6b-free-area2"])
def test_sector_counts_are_the_intervals_overlapping_each_sector(name: str) -> None:
    s = scene(name)
    counts = sector_counts(s)
    half = s.robot.approach_half_angle_deg
    assert counts.edges_deg[0] == -half and counts.edges_deg[-1] == half
    assert np.allclose(np.diff(counts.edges_deg), 1.0)
    layout = Layout.from_scene(s)
    _, beta, gamma, _ = obstacle_intervals(layout, layout.target, layout.all_present())
    for k, (a, b) in enumerate(zip(counts.edges_deg[:-1], counts.edges_deg[1:], strict=True)):
        expected = sum(1 for lo, hi in zip(np.degrees(beta - gamma), np.degrees(beta + gamma),
                                           strict=True) if lo < b and hi > a)
        assert counts.counts[k] == expected


def test_sector_counts_close_the_sectors_beyond_the_wall_window() -> None:
    s = scene("default")
    counts = sector_counts(s)
    layout = Layout.from_scene(s)
    lo, hi = (math.degrees(a) for a in wall_window(layout, layout.target))
    centres = counts.centres_deg
    assert np.array_equal(counts.closed, (centres < lo) | (centres > hi))
    assert counts.closed.any() and not counts.closed.all()


def test_lone_target_has_no_blocker_and_trapped_target_has_only_closed_sectors() -> None:
    assert not sector_counts(scene("single")).counts.any()
    assert sector_counts(scene("trapped-by-walls")).closed.all()


def test_fig6a_has_no_open_empty_sector_and_fig6b_has_one() -> None:
    a = sector_counts(scene("fig6a-no-free-direction"))
    b = sector_counts(scene("fig6b-free-area2"))
    assert not np.any((a.counts == 0) & ~a.closed)
    assert np.any((b.counts == 0) & ~b.closed)


# ------------------------------------------------------------------ episodes
def test_the_episode_figure_draws_the_executed_steps_with_their_ids(tmp_path: Path) -> None:
    from tamp.task.slide import Slide
    from tamp.viz import ExecutedStep, draw_episode
    from tamp.viz.topdown import episode_marks

    s = scene("default")
    steps = [ExecutedStep("pick", "o2", 263.7),
             ExecutedStep("push", "o0", 110.6, pushed=("o0", "o4"), push_distance=0.06),
             ExecutedStep("pick", "o6", 266.0, slide=Slide(distance=0.05, exit_phi=-1.4)),
             ExecutedStep("pick", s.target, 278.9)]
    marks = episode_marks(s, steps)
    assert [m.kind for m in marks] == ["pick", "push", "slide", "pick"]
    assert [m.label for m in marks] == ["1: o2", "2: push o0, o4 60 mm", "3: o6, slide",
                                        f"4: {s.target} (target)"]
    assert marks[-1].target and not marks[0].target
    assert len(marks[2].path) == 3  # a slide's two legs
    o0 = s.object("o0")
    push_end = marks[1].path[-1]
    assert math.hypot(push_end[0] - o0.x, push_end[1] - o0.y) == pytest.approx(0.06)
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        text = draw_episode(s, steps, tmp_path / "episode.svg").read_text()
    for label in ("1: o2", "3: o6, slide", "o5", "4 steps"):
        assert label in text
