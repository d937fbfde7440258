"""The shared vocabulary of the block diagram: signal names, order and units.

Every FMU wrapper and every test takes its names from here, so a rename happens in one place.
Conventions (plant/dynamics.py states them in full): world frame z up, ZYX Euler angles,
rotors 1..4 at +x_B, +y_B, -x_B, -y_B.
"""

POSITIONS = ("x", "y", "z")
ANGLES = ("phi", "theta", "psi")
COORDINATES = POSITIONS + ANGLES
VELOCITIES = tuple(f"{c}_dot" for c in COORDINATES)
STATE = COORDINATES + VELOCITIES

ROTORS = (1, 2, 3, 4)
ROTOR_COMMANDS = tuple(f"Omega2_{i}" for i in ROTORS)
DISTURBANCE_FORCES = ("F_dist_x", "F_dist_y", "F_dist_z")

UNIT_OF = {
    **{c: "m" for c in POSITIONS},
    **{c: "rad" for c in ANGLES},
    **{c: "m/s" for c in (f"{p}_dot" for p in POSITIONS)},
    **{c: "rad/s" for c in (f"{a}_dot" for a in ANGLES)},
}
DISPLAY_UNIT_OF = {
    **{a: "deg" for a in ANGLES},
    **{f"{a}_dot": "deg/s" for a in ANGLES},
}
