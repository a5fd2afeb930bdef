"""Figures of scenes and plans. Every module imports matplotlib lazily, inside its functions, so
importing the task layer (or this package) never pays for it."""

from tamp.viz.topdown import ExecutedStep, draw_episode, draw_plan

__all__ = ["ExecutedStep", "draw_episode", "draw_plan"]
