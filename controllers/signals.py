"""The reference vocabulary of the control blocks: names, order and units of the reference.

The reference trajectory FMU writes these signals and both controllers read them, so the order
here is the order of every `ref12` tuple in the laws: values, then first derivatives, then
second derivatives, each in the order x, y, z, psi. Plant state names come from plant.signals.
"""

from quadcosim.plant.signals import DISPLAY_UNIT_OF, STATE, UNIT_OF

REFERENCE = ("x_ref", "y_ref", "z_ref", "psi_ref")
REFERENCE_DOTS = tuple(f"{n}_dot" for n in REFERENCE)
REFERENCE_DDOTS = tuple(f"{n}_ddot" for n in REFERENCE)
REFERENCE_SIGNALS = REFERENCE + REFERENCE_DOTS + REFERENCE_DDOTS

_POSITION_UNITS = ("m", "m/s", "m/s2")
_ANGLE_UNITS = ("rad", "rad/s", "rad/s2")

REFERENCE_UNIT_OF = {
    name: (_ANGLE_UNITS if name.startswith("psi") else _POSITION_UNITS)[order]
    for order, names in enumerate((REFERENCE, REFERENCE_DOTS, REFERENCE_DDOTS))
    for name in names
}
REFERENCE_DISPLAY_UNIT_OF = {"psi_ref": "deg", "psi_ref_dot": "deg/s"}

CONTROLLER_INPUTS = STATE + REFERENCE_SIGNALS
CONTROLLER_INPUT_UNIT_OF = {**UNIT_OF, **REFERENCE_UNIT_OF}
CONTROLLER_INPUT_DISPLAY_UNIT_OF = {**DISPLAY_UNIT_OF, **REFERENCE_DISPLAY_UNIT_OF}

_MEANING = {
    "x": "x position of B", "y": "y position of B", "z": "height of B, z up",
    "phi": "ZYX Euler roll angle", "theta": "ZYX Euler pitch angle",
    "psi": "ZYX Euler yaw angle",
}
REFERENCE_DESCRIPTION = {
    **{f"{c}_ref": f"Reference {_MEANING[c]}" for c in ("x", "y", "z", "psi")},
    **{f"{n}_dot": f"First time derivative of {n}" for n in REFERENCE},
    **{f"{n}_ddot": f"Second time derivative of {n}" for n in REFERENCE},
}
CONTROLLER_INPUT_DESCRIPTION = {
    **{c: f"Measured {_MEANING[c]} (plant output {c})" for c in _MEANING},
    **{f"{c}_dot": f"Measured time derivative of {c} (plant output {c}_dot)" for c in _MEANING},
    **REFERENCE_DESCRIPTION,
}

CONTROLLER_TIMING = (
    "Outputs are a memoryless function of the current inputs (direct feedthrough): after "
    "fmi2SetReal the next fmi2GetReal returns the command for those inputs; doStep(t, h) only "
    "advances time; a master holds the command over [t, t+h] (zero-order hold)."
)
