"""ease_of_reach: the Ease-of-Reach Score (ERS) of a wheelchair-mounted Kinova JACO.

Implements Abolghasemi, Rahmatizadeh, Behal and Bölöni, "A real-time technique for positioning a
wheelchair-mounted robotic arm for household manipulation tasks" (AAAI). Lengths are metres, angles
radians, the world frame has z up.
"""

__version__ = "0.1.0"
