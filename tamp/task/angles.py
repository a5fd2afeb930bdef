"""Angle arithmetic shared by the task layer's modules (numpy only)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["wrap"]


def wrap(angle: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles (rad) to [-pi, pi)."""
    return (np.asarray(angle) + math.pi) % (2.0 * math.pi) - math.pi
