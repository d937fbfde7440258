"""`quadcosim new-controller`: a ready controller FMU source with the loop's interface declared.

The generated file is one module with three parts, as the project's own controllers are split
over controllers/ and fmu_wrappers/: a parameter dataclass (each gain declared once, with unit,
range and description, feeding the FMU's XML and its checks), a law with
`command(state12, ref12)`, and the pythonfmu slave that wires them to the loop's 24 inputs and
four rotor commands. Its body is a PD-plus-gravity hover-and-track law, to be replaced.
"""

import keyword
import re
from pathlib import Path

from quadcosim.errors import SetupError

_NAME = re.compile(r"[a-z][a-z0-9_]*\Z")


class ScaffoldError(SetupError):
    """A controller name or target folder the scaffold cannot use."""


def class_name(name: str) -> str:
    """The FMU's model identifier for a snake_case `name`: my_pd -> MyPd."""
    return "".join(part.capitalize() for part in name.split("_") if part)


def name_problem(name: str) -> str | None:
    """Why `name` cannot name a controller module (None: it can)."""
    if not _NAME.match(name) or keyword.iskeyword(name) or name.endswith("_"):
        return (f"controller name {name!r}: use snake_case letters, digits and single "
                "underscores, starting with a letter (e.g. my_pd)")
    if "__" in name:
        return f"controller name {name!r}: no double underscores (e.g. my_pd)"
    return None


def new_controller(name: str, folder: Path, *, force: bool = False) -> list[Path]:
    """Write a controller module and its test into `folder`.

    Parameters
    ----------
    name : str
        snake_case module name; the FMU is called `class_name(name)`.
    folder : Path
        Where to write `<name>.py` and `test_<name>.py` (made if missing).
    force : bool
        Overwrite files that exist.

    Returns
    -------
    list of Path
        The files written.

    Raises
    ------
    ScaffoldError
        For a name that is no module name, or files that exist without `force`.
    """
    if problem := name_problem(name):
        raise ScaffoldError(problem)
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ScaffoldError(f"--dir {folder} is a file; give a folder")
    files = {folder / f"{name}.py": CONTROLLER.format(name=name, cls=class_name(name)),
             folder / f"test_{name}.py": TEST.format(name=name, cls=class_name(name))}
    existing = [str(p) for p in files if p.exists()]
    if existing and not force:
        raise ScaffoldError(f"{', '.join(existing)} exist(s); choose another name or --force")
    folder.mkdir(parents=True, exist_ok=True)
    for path, text in files.items():
        path.write_text(text, encoding="utf-8")
    return list(files)


CONTROLLER = '''"""{cls}: a quadrotor path-tracking controller for the quadcosim loop.

Made with `quadcosim new-controller {name}`; build it with
`quadcosim build {name}.py -o .` and run it in the paper's loop with
`quadcosim run --controller {cls}.fmu`.

The body is a PD-plus-gravity law, a starting point to replace: position PD plus gravity
compensation gives the thrust and the desired roll and pitch (small-angle inversion), and an
attitude PD with the reference yaw gives the torques, mapped to the rotors by the untilted mixer.

Interface (the loop's signal names): inputs x, y, z, phi, theta, psi and their *_dot (the plant
state), x_ref, y_ref, z_ref, psi_ref with *_dot and *_ddot (the reference); outputs Omega2_1..4
(raw: the plant clamps them). Parameters: the design constants (m, l, b, k_tau, g, Ixx, Iyy,
Izz, Table 1) and the gains below.
"""

import math
from collections.abc import Sequence
from dataclasses import dataclass

from quadcosim.controllers.design_model import DesignConstants, wrap_angle
from quadcosim.fmu_wrappers.base import parameters_of
from quadcosim.fmu_wrappers.controller_io import INPUTS, command_outputs
from quadcosim.fmu_wrappers.controller_io import ControllerSlave as Fmi2Slave
from quadcosim.quantity import POSITIVE, Bounds, quantity, require_valid


@dataclass
class {cls}Parameters(DesignConstants):
    """The gains; each field is declared once and becomes an FMU parameter with its range."""

    kp_pos: float = quantity(4.0, "1/s2", "Position proportional gain", bounds=POSITIVE)
    kd_pos: float = quantity(3.0, "1/s", "Position derivative gain", bounds=POSITIVE)
    kp_att: float = quantity(60.0, "1/s2", "Roll and pitch proportional gain", bounds=POSITIVE)
    kd_att: float = quantity(12.0, "1/s", "Roll and pitch derivative gain", bounds=POSITIVE)
    kp_yaw: float = quantity(8.0, "1/s2", "Yaw proportional gain", bounds=POSITIVE)
    kd_yaw: float = quantity(5.0, "1/s", "Yaw derivative gain", bounds=POSITIVE)
    max_tilt: float = quantity(math.radians(30.0), "rad", "Limit on desired roll and pitch",
                               "deg", bounds=Bounds(0.0, math.pi / 2, open=True))


class {cls}Law:
    """The law for one parameter set: `command(state, ref)` gives Omega_i^2."""

    def __init__(self, p: {cls}Parameters) -> None:
        require_valid(p, "{name}")
        self.p = p
        self.per_thrust = 1.0 / (4.0 * p.b)
        self.per_torque = 1.0 / (2.0 * p.l * p.b)
        self.per_yaw = 1.0 / (4.0 * p.k_tau)

    def command(self, state: Sequence[float],
                ref: Sequence[float]) -> tuple[float, float, float, float]:
        """Omega_i^2 for the 12 plant states and the 12 reference signals (loop order)."""
        p = self.p
        x, y, z, phi, theta, psi, xd, yd, zd, phid, thd, psid = state
        xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, psirdd = ref
        ax = xrdd + p.kp_pos * (xr - x) + p.kd_pos * (xrd - xd)
        ay = yrdd + p.kp_pos * (yr - y) + p.kd_pos * (yrd - yd)
        az = zrdd + p.kp_pos * (zr - z) + p.kd_pos * (zrd - zd)
        tilt = math.cos(phi) * math.cos(theta)
        thrust = max(p.m * (p.g + az) / tilt, 0.0) if tilt > 0.0 else 0.0
        sp, cp = math.sin(psi), math.cos(psi)
        limit = p.max_tilt
        phi_d = min(max((ax * sp - ay * cp) / p.g, -limit), limit)
        theta_d = min(max((ax * cp + ay * sp) / p.g, -limit), limit)
        tau_x = p.Ixx * (p.kp_att * (phi_d - phi) - p.kd_att * phid)
        tau_y = p.Iyy * (p.kp_att * (theta_d - theta) - p.kd_att * thd)
        tau_z = p.Izz * (psirdd + p.kp_yaw * wrap_angle(psir - psi)
                         + p.kd_yaw * (psird - psid))
        c, yaw = thrust * self.per_thrust, tau_z * self.per_yaw
        roll, pitch = tau_x * self.per_torque, tau_y * self.per_torque
        return (c - pitch + yaw, c + roll - yaw, c + pitch + yaw, c - roll - yaw)


class {cls}(Fmi2Slave):
    """The slave: the loop's inputs, four rotor commands, the parameters above."""

    description = "{cls}: PD-plus-gravity quadrotor path tracking (made with quadcosim)"
    PARAMETERS, LAW = {cls}Parameters, {cls}Law
    VARIABLES = (INPUTS + command_outputs(", PD plus gravity")
                 + parameters_of({cls}Parameters))
'''

TEST = '''"""Tests of {cls}: run `python -m pytest test_{name}.py` beside {name}.py."""

import importlib.util
import math
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent


def load():
    spec = importlib.util.spec_from_file_location("{name}", HERE / "{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_hover_at_the_reference_asks_for_the_weight():
    module = load()
    p = module.{cls}Parameters()
    law = module.{cls}Law(p)
    state = [0.0] * 12
    ref = [0.0] * 12
    hover = p.m * p.g / (4.0 * p.b)
    assert law.command(state, ref) == pytest.approx((hover,) * 4, rel=1e-12)


def test_an_offset_below_the_path_asks_for_more_thrust():
    module = load()
    law = module.{cls}Law(module.{cls}Parameters())
    below = law.command([0.0, 0.0, -0.1] + [0.0] * 9, [0.0] * 12)
    level = law.command([0.0] * 12, [0.0] * 12)
    assert all(b > h for b, h in zip(below, level))


def test_the_fmu_tracks_the_paper_path(tmp_path):
    from quadcosim import closed_loop, load_scenario, run_system
    from quadcosim.fmu_wrappers.build import build_file

    fmu, problems = build_file(HERE / "{name}.py", tmp_path)
    assert not problems, problems
    system = closed_loop(load_scenario(), controller=fmu).with_experiment(stop=15.0)
    outcome = run_system(system, tmp_path / "run")
    assert outcome.result.status == "completed", outcome.result.message
    assert math.isfinite(outcome.metrics["position_error_rms_after_10s_m"])
    assert outcome.metrics["position_error_rms_after_10s_m"] < 0.10
'''
