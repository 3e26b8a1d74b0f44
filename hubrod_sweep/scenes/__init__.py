"""The scenes: what each one's case takes and gives, and the modes scene's eigenproblem.

``SCENES`` maps a scene's name to its declaration (``outputs.Scene``): its outputs, once,
with their dimensions, units and traits, and the forcing's breakpoints.
"""

from hubrod_sweep.scenes import modes, prescribed, torque
from hubrod_sweep.scenes.outputs import Scene

SCENES: dict[str, Scene] = {s.name: s for s in (prescribed.SCENE, torque.SCENE, modes.SCENE)}

__all__ = ["SCENES", "Scene"]
