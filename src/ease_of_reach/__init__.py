"""ease_of_reach: the Ease-of-Reach Score (ERS) of a wheelchair-mounted robot arm (default: a Kinova JACO).

Implements Abolghasemi, Rahmatizadeh, Behal and Bölöni, "A real-time technique for positioning a
wheelchair-mounted robotic arm for household manipulation tasks" (AAAI). Lengths are metres, angles
radians, the world frame has z up.
"""

__version__ = "0.1.0"

# The Python API a robot program calls in its loop (see the README):
#   scene = ease_of_reach.load_scene("scene.yaml"); m = ease_of_reach.estimate(scene); m.ers[iy, ix]
from .scene import load_scene  # noqa: E402
from .estimate import estimate  # noqa: E402  (binds the function over the submodule's name)

__all__ = ["load_scene", "estimate", "__version__"]
