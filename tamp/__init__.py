"""vfh-tamp: task and motion planning for grasping a target in clutter.

Layers (docs/design.md#layers): :mod:`tamp.scene` (the immutable input), :mod:`tamp.task` (planar,
numpy-only obstacle selection), the motion layer (robot, simulated world, OMPL) and the executor.
"""

from tamp.scene import Scene, SceneError, SceneObject

__version__ = "0.1.0"
__all__ = ["Scene", "SceneError", "SceneObject", "__version__"]
