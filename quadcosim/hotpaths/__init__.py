"""The generated hot paths: every template, and the one compiler that turns them into functions.

Three hot paths are written as text and compiled, not written as functions, because there a
Python call costs as much as several float operations (the figures: docs/performance.md,
"Generated hot paths"):
- the plant's RK4 step, its four stage evaluations written out (quadcosim.plant.dynamics);
- the design model's maps, and the IDA-PBC law with them spliced in, one law per damping
  reading (quadcosim.controllers.design_model, quadcosim.controllers.idapbc);
- the master's stepping loop, every transfer and doStep of one system written out
  (quadcosim.orchestrator.engine.master).

The modules named compile these texts with `compiled_function`, which files each text with
linecache (tracebacks, debuggers and inspect show its lines) and in GENERATED, from which
`python -m quadcosim.hotpaths dump DIR` writes each one out as a file that ruff and a reviewer
can read. Standard library only: the plant and controller FMUs carry this module.
"""

import linecache
from collections.abc import Callable
from dataclasses import dataclass

# The first line of every generated text: why it is generated, and where that is measured.
_WHY = "# Generated: {} (docs/performance.md#generated-hot-paths).\n"


@dataclass(frozen=True)
class Generated:
    """One text compiled by `compiled_function`, with what `dump` needs to write it out.

    Attributes
    ----------
    module, name, variant : str
        The arguments it was compiled with.
    filename : str
        The name its lines are filed under (tracebacks show it).
    source : str
        The text, as it runs.
    globals : dict[str, str | None]
        The namespace it was given: each name's object as 'module:qualname', None for one that
        cannot be imported by name.
    """

    module: str
    name: str
    variant: str
    filename: str
    source: str
    globals: dict[str, str | None]


GENERATED: dict[str, Generated] = {}  # every text compiled in this process, by its file name


def _origin(value: object) -> str | None:
    """'module:qualname' of an object that can be imported by name, else None."""
    module, qualname = getattr(value, "__module__", None), getattr(value, "__qualname__", None)
    if not isinstance(module, str) or not isinstance(qualname, str) or "<" in qualname:
        return None
    return f"{module}:{qualname}"


def compiled_function(name: str, source: str, module: str, namespace: dict[str, object],
                      variant: str = "") -> Callable:
    """The function that a text defines, compiled.

    Parameters
    ----------
    name : str
        The function `source` defines.
    source : str
        Python source text defining `name` (and possibly more).
    module : str
        The function's ``__name__`` (and ``__module__``).
    namespace : dict[str, object]
        The globals the text reads, besides the builtins.
    variant : str
        A label for one of several texts that define the same function (the text is filed
        under module, name and variant, so each keeps its own lines).

    Returns
    -------
    Callable
        The function, its lines registered with linecache (tracebacks, debuggers and
        inspect.getsource show them) and the text filed in GENERATED.
    """
    filename = f"<{module}.{name}{f'[{variant}]' if variant else ''}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    GENERATED[filename] = Generated(module, name, variant, filename, source,
                                    {key: _origin(value) for key, value in namespace.items()})
    scope = {"__name__": module, **namespace}
    exec(compile(source, filename, "exec"), scope)
    return scope[name]


# --- the plant's RK4 step: quadcosim.plant.dynamics.QuadrotorDynamics -----------------------

# One stage evaluation, the text the two functions below share: RK4 holds it four times.
# {f}, {t}, {p} are the attitude, {fd}, {td}, {pd} its rates; the six accelerations land in
# {k}0..{k}5.
_STAGE = """
    sf, cf = sin({f}), cos({f})
    st, ct = sin({t}), cos({t})
    sp, cp = sin({p}), cos({p})
    # Body angular velocity omega = W eta_dot.
    ctpsid = ct * {pd}
    wx = {fd} - st * {pd}
    wy = cf * {td} + sf * ctpsid
    wz = cf * ctpsid - sf * {td}
    if disturbed:
        ax_f, ay_f, az_f, tcx, tcy, tcz = self._with_disturbance(sp, cp, st, ct, sf, cf, load,
                                                                 f_dist)
    # Euler's equation about the centre of mass: I_com alpha = tau_com - omega x I_com omega.
    hx = Cxx * wx + Cxy * wy + Cxz * wz
    hy = Cxy * wx + Cyy * wy + Cyz * wz
    hz = Cxz * wx + Cyz * wy + Czz * wz
    ex = tcx - (wy * hz - wz * hy)
    ey = tcy - (wz * hx - wx * hz)
    ez = tcz - (wx * hy - wy * hx)
    ax = J11 * ex + J12 * ey + J13 * ez
    ay = J12 * ex + J22 * ey + J23 * ez
    az = J13 * ex + J23 * ey + J33 * ez
    # Acceleration of B in body axes, gravity aside: a_com - alpha x r - omega x (omega x r).
    wr = wx * rx + wy * ry + wz * rz
    ww = wx * wx + wy * wy + wz * wz
    bx = ax_f - (ay * rz - az * ry) - wx * wr + rx * ww
    by = ay_f - (az * rx - ax * rz) - wy * wr + ry * ww
    bz = az_f - (ax * ry - ay * rx) - wz * wr + rz * ww
    # R b = Rz(psi) Ry(theta) Rx(phi) b, one plane rotation after the other (1: after Rx,
    # 2: after Ry).
    by1, bz1 = cf * by - sf * bz, sf * by + cf * bz
    bx2, bz2 = ct * bx + st * bz1, ct * bz1 - st * bx
    # eta_ddot = W^-1 (alpha - W_dot eta_dot); with sf^2 + cf^2 = 1, W_dot eta_dot enters
    # through the two products wdot_1 and wdot_2.
    thpsid = {td} * {pd}
    wdot_1 = {fd} * {td} + st * thpsid
    wdot_2 = ctpsid * {fd}
    psi_dd = (sf * ay + cf * az + wdot_1) / ct
    {k}0 = cp * bx2 - sp * by1
    {k}1 = sp * bx2 + cp * by1
    {k}2 = bz2
    {k}3 = ax + ct * thpsid + st * psi_dd + n3
    {k}4 = cf * ay - sf * az - wdot_2 + n4
    {k}5 = psi_dd + n5
"""

# What every stage reads: the constants, the load (`disturbed` adds f_dist to it per stage).
_STAGE_CONSTANTS = """
    rx, ry, rz, Cxx, Cyy, Czz, Cxy, Cxz, Cyz, J11, J12, J13, J22, J23, J33 = self.stage_terms
    ax_f, ay_f, az_f, tcx, tcy, tcz = load
    disturbed = f_dist[0] or f_dist[1] or f_dist[2]
"""

STAGE_ACCELERATIONS = (
    _WHY.format("the stage text that rk4_step holds four times") + '''\
def stage_accelerations(self, phi, theta, psi, phid, thd, psid, load, f_dist, spin_noise):
    """q_ddot without gravity and linear noise, from the attitude and its rates alone:
    position and linear velocity do not enter (no aerodynamic drag in model (2)), which lets
    the RK4 stages carry 6 numbers, not 12, and the accelerations held over a step (gravity,
    linear noise) join once per step. `load` is `self.load(wrench)`, `spin_noise` the noise
    on (phi, theta, psi)_ddot."""
''' + _STAGE_CONSTANTS + """    n3, n4, n5 = spin_noise
""" + _STAGE.format(f="phi", t="theta", p="psi", fd="phid", td="thd", pd="psid", k="a") + """
    return (a0, a1, a2, a3, a4, a5)
""")

# What the lagged step reads instead of `load`: one load per stage (the rotors move in a step).
_STAGE_LOADS = """    load, load_b, load_c, load_d = loads
"""
_NEXT_LOAD = """    load = {load}
    ax_f, ay_f, az_f, tcx, tcy, tcz = load
"""


def _rk4_step_text(name: str, load: str, doc: str, lagged: bool) -> str:
    """The RK4 step under one load held over the step, or (lagged) one load per stage."""
    def next_load(stage: str) -> str:
        return _NEXT_LOAD.format(load=f"load_{stage}") if lagged else ""

    return (
        _WHY.format("the four stage evaluations inline, without calls")
        + f"def {name}(self, s, {load}, f_dist, noise, h):\n" + doc
        + (_STAGE_LOADS if lagged else "") + _STAGE_CONSTANTS + """\
    x, y, z, f, t, p, xd, yd, zd, fd, td, pd = s
    n0, n1, n2, n3, n4, n5 = noise
    gz = n2 - self.g
    hh = 0.5 * h
""" + _STAGE.format(f="f", t="t", p="p", fd="fd", td="td", pd="pd", k="a") + """
    f2, t2, p2 = f + hh * fd, t + hh * td, p + hh * pd
    fd2, td2, pd2 = fd + hh * a3, td + hh * a4, pd + hh * a5
""" + next_load("b")
        + _STAGE.format(f="f2", t="t2", p="p2", fd="fd2", td="td2", pd="pd2", k="b") + """
    f3, t3, p3 = f + hh * fd2, t + hh * td2, p + hh * pd2
    fd3, td3, pd3 = fd + hh * b3, td + hh * b4, pd + hh * b5
""" + next_load("c")
        + _STAGE.format(f="f3", t="t3", p="p3", fd="fd3", td="td3", pd="pd3", k="c") + """
    f4, t4, p4 = f + h * fd3, t + h * td3, p + h * pd3
    fd4, td4, pd4 = fd + h * c3, td + h * c4, pd + h * c5
""" + next_load("d")
        + _STAGE.format(f="f4", t="t4", p="p4", fd="fd4", td="td4", pd="pd4", k="d") + """
    h6, hq, h2 = h / 6.0, h * h / 6.0, hh * h
    return [
        x + h * xd + hq * (a0 + b0 + c0) + h2 * n0,
        y + h * yd + hq * (a1 + b1 + c1) + h2 * n1,
        z + h * zd + hq * (a2 + b2 + c2) + h2 * gz,
        f + h6 * (fd + 2.0 * (fd2 + fd3) + fd4),
        t + h6 * (td + 2.0 * (td2 + td3) + td4),
        p + h6 * (pd + 2.0 * (pd2 + pd3) + pd4),
        xd + h6 * (a0 + 2.0 * (b0 + c0) + d0) + h * n0,
        yd + h6 * (a1 + 2.0 * (b1 + c1) + d1) + h * n1,
        zd + h6 * (a2 + 2.0 * (b2 + c2) + d2) + h * gz,
        fd + h6 * (a3 + 2.0 * (b3 + c3) + d3),
        td + h6 * (a4 + 2.0 * (b4 + c4) + d4),
        pd + h6 * (a5 + 2.0 * (b5 + c5) + d5),
    ]
""")


RK4_STEP = _rk4_step_text("rk4_step", "load", '''\
    """One classical RK4 step of length h under `load` (what `load` or `rotor_load` return)
    and the world force f_dist, both held over the step like the noise (6 accelerations).

    The stages only need the attitude and its rates; the position update of RK4 is then
    xi + h xi_dot + h^2/6 (a1 + a2 + a3), exactly what the 12-state scheme computes, and an
    acceleration g_c constant over the step (gravity, linear noise) adds h^2/2 g_c to the
    position and h g_c to the velocity."""
''', lagged=False)

RK4_STEP_LAGGED = _rk4_step_text("rk4_step_lagged", "loads", '''\
    """rk4_step with one load per stage, `loads` = (load_a, load_b, load_c, load_d): the load
    of the rotor speeds at each RK4 stage when they lag their command (the first-order lag is
    linear, so its stage values are known before the step; quadcosim.plant.vehicle).
    The position update xi + h xi_dot + h^2/6 (a1 + a2 + a3) holds for stage accelerations
    that differ, so it is the same as rk4_step's."""
''', lagged=True)


# --- the design model's maps: quadcosim.controllers.design_model.DesignModel -----------------

# Each map is written once, as a piece of text: the DesignModel methods below are compiled from
# the pieces, and the IDA-PBC law splices them in. The pieces read the attitude as sf, cf, st,
# ct, sp, cp (sin phi, cos phi, ...) with the products sf_ct, cf_ct (ATTITUDE: once per call,
# however many maps follow) and their constants by the names the `*_terms` tuples of
# DesignModel unpack to.
ATTITUDE = """
    sf_ct, cf_ct = sf * ct, cf * ct
"""

# A generalized vector v0..v5 in body axes: f = R' v_xi in fx, fy, fz and t = W v_eta in tx,
# ty, tz.
TO_BODY = """
    a = cp * v0 + sp * v1
    b = cp * v1 - sp * v0
    c = st * a + ct * v2
    fx, fy, fz = ct * a - st * v2, sf * c + cf * b, cf * c - sf * b
    tx, ty, tz = v3 - st * v5, cf * v4 + sf_ct * v5, cf_ct * v5 - sf * v4
"""

# B_J' v = B_M' [f; t] from TO_BODY's f and t, into bt0..bt3.
TRANSPOSE = """
    axial, lat1, lat2, yaw = C * fz, S * fx, S * fy, K * tz
    bt0, bt1 = axial - lat1 - L * ty + yaw, axial - lat2 + L * tx - yaw
    bt2, bt3 = axial + lat1 + L * ty + yaw, axial + lat2 - L * tx - yaw
"""

# B_J^# v from TO_BODY's f and t, into u0..u3: PSEUDO_INVERSE_TIMES's docstring explains it.
PSEUDO_INVERSE = """
    h1, h2, h3 = 0.5 * (tx - sigma * fy), 0.5 * (ty + sigma * fx), 0.5 * tz
    # A = W W' + s diag(1, 1, 0), solved by its cofactors (symmetric positive definite).
    a11, a12, a13 = s + 1.0 + st * st, -st * sf_ct, -st * cf_ct
    a22, a23, a33 = s + cf * cf + sf_ct * sf_ct, -sf * cf * st * st, sf * sf + cf_ct * cf_ct
    c11, c12, c13 = a22 * a33 - a23 * a23, a13 * a23 - a12 * a33, a12 * a23 - a13 * a22
    c22, c23, c33 = a11 * a33 - a13 * a13, a12 * a13 - a11 * a23, a11 * a22 - a12 * a12
    inv_det = 1.0 / (a11 * c11 + a12 * c12 + a13 * c13)
    tau1 = (c11 * h1 + c12 * h2 + c13 * h3) * inv_det
    tau2 = (c12 * h1 + c22 * h2 + c23 * h3) * inv_det
    tau3 = (c13 * h1 + c23 * h2 + c33 * h3) * inv_det
    collective, w_yaw = fz * per_collective, tau3 * per_yaw
    w13, w24 = -tau2 * per_pair, tau1 * per_pair
    u0, u1 = collective + w_yaw + w13, collective - w_yaw + w24
    u2, u3 = collective + w_yaw - w13, collective - w_yaw - w24
"""

# The roll and pitch entries of grad_q H, into d_phi and d_theta; the z entry is `weight`.
# -1/2 q_dot' dM/dq_k q_dot = -omega' I dW/dq_k eta_dot (the opposite of the Lagrangian dK/dq at
# constant q_dot), with dW/dphi eta_dot = (0, wz, -wy), dW/dtheta eta_dot = -psi_dot (ct,
# sf st, cf st).
ATTITUDE_GRADIENT = """
    wx = phi_dot - st * psi_dot
    wy = cf * theta_dot + sf_ct * psi_dot
    wz = cf_ct * psi_dot - sf * theta_dot
    d_phi = Izz_Iyy * wy * wz
    d_theta = psi_dot * (Ixx * wx * ct + st * (Iyy * wy * sf + Izz * wz * cf))
"""

# The methods are compiled from the texts the law splices in, so that both compute alike.
_SPLICED = _WHY.format("the texts that the IDA-PBC law splices in")

TRANSPOSE_TIMES = (_SPLICED + '''\
def transpose_times(self, att: "tuple[float, ...]",
                    v: "Sequence[float]") -> "tuple[float, float, float, float]":
    """B_J(q)' v for a generalized force or velocity v (6): B_M' [R' v_xi; W v_eta]."""
    sf, cf, st, ct, sp, cp = att
    v0, v1, v2, v3, v4, v5 = v
    S, C, L, K = self.transpose_terms
''' + ATTITUDE + TO_BODY + TRANSPOSE + """    return (bt0, bt1, bt2, bt3)
""")

PSEUDO_INVERSE_TIMES = (_SPLICED + '''\
def pseudo_inverse_times(self, att: "tuple[float, ...]",
                         v: "Sequence[float]") -> "tuple[float, float, float, float]":
    """B_J^# v = (B_J' B_J)^-1 B_J' v, the Moore-Penrose solution (B_J has full column rank
    while |theta| < 90 deg and k_tau > 0).

    Solved in the rotor-pair basis u = T w, w = (collective, yaw, rotors 1-3, rotors 2-4),
    where the columns of B_M T are orthogonal: 4C e3, 4K e6, -2S e1 - 2L e5, -2S e2 + 2L e4.
    With R'R = I the collective decouples (w = f_z / 4C for the body-axis force f = R' v_xi)
    and the rest is one 3x3 solve in torque space, (W W' + s diag(1, 1, 0)) tau = h, for
    tau = (L w_24, -L w_13, 2K w_yaw), s = (S/L)^2 and h = (t_x - sigma f_y, t_y + sigma f_x,
    t_z) / 2, t = W v_eta, sigma = S/L: cheaper than a Cholesky solve of the 4x4 normal
    equations."""
    sf, cf, st, ct, sp, cp = att
    v0, v1, v2, v3, v4, v5 = v
    sigma, s, per_collective, per_yaw, per_pair = self.pseudo_inverse_terms
''' + ATTITUDE + TO_BODY + PSEUDO_INVERSE + """    return (u0, u1, u2, u3)
""")

GRAD_Q_HAMILTONIAN = (_SPLICED + '''\
def grad_q_hamiltonian(self, att: "tuple[float, ...]", phi_dot: float,
                       theta_dot: float, psi_dot: float) -> "tuple[float, ...]":
    """grad_q H at constant momentum p: m g e3 for the position, ATTITUDE_GRADIENT for roll
    and pitch; nothing depends on x, y or psi."""
    sf, cf, st, ct = att[0], att[1], att[2], att[3]
    weight, Ixx, Iyy, Izz, Izz_Iyy = self.gradient_terms
''' + ATTITUDE + ATTITUDE_GRADIENT + """    return (0.0, 0.0, weight, d_phi, d_theta, 0.0)
""")


# --- the IDA-PBC law: quadcosim.controllers.idapbc.IdaPbc.command ----------------------------

# The damping readings as two lines of text each: what enters B_J' (v0..v5, from the velocity
# errors e0..e5) and u_aa (aa0..aa3, from B_J' v in bt0..bt3).
_DAMPED_INPUT = {
    0: "v0, v1, v2, v3, v4, v5 = k1 * e0, k2 * e1, k3 * e2, k4 * e3, k5 * e4, k6 * e5",
    1: "v0, v1, v2, v3, v4, v5 = e0, e1, e2, e3, e4, e5",
    2: "v0, v1, v2, v3, v4, v5 = e0, e1, e2, e3, e4, e5",
}
_DAMPED_OUTPUT = {
    0: "aa0, aa1, aa2, aa3 = -bt0, -bt1, -bt2, -bt3",
    1: "aa0, aa1, aa2, aa3 = -k1 * bt0, -k2 * bt1, -k3 * bt2, -k4 * bt3",
    2: "aa0, aa1, aa2, aa3 = (-kv_passive * bt0, -kv_passive * bt1, -kv_passive * bt2,\n"
       "                          -kv_passive * bt3)",
}
_COMMAND_START = _WHY.format("the design model's maps inline, without calls") + '''\
def command(self, state: "Sequence[float]",
            ref: "Sequence[float]") -> "tuple[float, float, float, float]":
    """Omega_i^2 (raw, unsaturated) for the measured state (12, quadcosim.plant.signals.STATE order)
    and the reference (12, quadcosim.controllers.signals.REFERENCE_SIGNALS order)."""
    x, y, z, phi, theta, psi, x_dot, y_dot, z_dot, phi_dot, theta_dot, psi_dot = state
    xr, yr, zr, psir, xrd, yrd, zrd, psird, xrdd, yrdd, zrdd, psirdd = ref
    m_d, Ixx_d, Iyy_d, Izz_d, kp1, kp2, kp3, kp4, k1, k2, k3, k4, k5, k6, kv_passive = (
        self.law_terms)
    model = self.model
    weight, Ixx, Iyy, Izz, Izz_Iyy = model.gradient_terms
    sigma, s, per_collective, per_yaw, per_pair = model.pseudo_inverse_terms
    S, C, L, K = model.transpose_terms
    sf, cf, st, ct, sp, cp = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
    ex, ey, ez, epsi = x - xr, y - yr, z - zr, wrap_angle(psi - psir)
    e0, e1, e2 = x_dot - xrd, y_dot - yrd, z_dot - zrd
    e3, e4, e5 = phi_dot, theta_dot, psi_dot - psird
'''

_COMMAND_END = '''
    # H_d = 1/2 q_dot_e' M_d q_dot_e + U_d(q_e), the closed-loop storage function.
    kinetic = (m_d * (e0 * e0 + e1 * e1 + e2 * e2) + Ixx_d * e3 * e3 + Iyy_d * e4 * e4
               + Izz_d * e5 * e5)
    potential = kp1 * ex * ex + kp2 * ey * ey + kp3 * ez * ez + kp4 * epsi * epsi
    self.H_d = 0.5 * (kinetic + potential)
    self.u_me, self.u_aa = (u0, u1, u2, u3), (aa0, aa1, aa2, aa3)
    return (u0 + aa0, u1 + aa1, u2 + aa2, u3 + aa3)
'''


def ida_pbc_command(damping: int) -> str:
    """The text of IdaPbc.command for one damping reading: eq. (23) and the damping term with
    the design model's maps spliced in, so that of its calls only wrap_angle is left.

    Parameters
    ----------
    damping : int
        The reading of eq. (16): 0, 1 or 2 (quadcosim.controllers.idapbc.DAMPING_READINGS).

    Returns
    -------
    str
        Source text defining ``command(self, state, ref)``; it reads the globals sin, cos,
        wrap_angle and Sequence (its annotations).
    """
    return (_COMMAND_START + ATTITUDE + ATTITUDE_GRADIENT
            + "\n    # u_me = B_J^# (grad_q H - grad U_d + M_d q_r_ddot), eq. (23).\n"
            "    v0, v1 = m_d * xrdd - kp1 * ex, m_d * yrdd - kp2 * ey\n"
            "    v2 = weight + m_d * zrdd - kp3 * ez\n"
            "    v3, v4, v5 = d_phi, d_theta, Izz_d * psirdd - kp4 * epsi\n"
            + TO_BODY + PSEUDO_INVERSE
            + f"\n    # u_aa, the damping term in reading {damping}.\n"
            f"    {_DAMPED_INPUT[damping]}\n"
            + TO_BODY + TRANSPOSE + f"    {_DAMPED_OUTPUT[damping]}\n" + _COMMAND_END)


# --- the master's stepping loop: quadcosim.orchestrator.engine.master -----------------------

# Per step: the transfers in order, the observers at output instants, fmi2DoStep on every
# component; the first refusal ends the run. `terms` holds, flat, each transfer's (function,
# component, refs, n, values, name) and each component's (do_step, component, name).
_STEPS = _WHY.format("this system's transfers and doSteps inline, without loops") + """\
def take_steps(master, observers, steps, start, h, every, poll, terms):
    [{names}] = terms
{step_arguments}    for k in range(steps):
        t = start + k * h
{transfers}        if k % poll == 0:
            if master.stop_requested:
                master._record(t, observers)  # the state where the run stops
                raise KeyboardInterrupt
            if k % every == 0:
                master._record(t, observers)
{do_steps}        master.completed = k + 1
"""
_STEP_ARGUMENTS = """    step_size, no_rejection = c_double(h), c_int(1)
"""
_TRANSFER = """        status = f{i}(c{i}, refs{i}, n{i}, values{i})
        if status > 1:
            master._fail(name{i}, f{i}.__name__, status, t)
"""
_NOW = """        now = c_double(t)
"""
_DO_STEP = """        status = do_step{i}(s{i}, now, step_size, no_rejection)
        if status > 1:
            master._fail(stepper{i}, "fmi2DoStep", status, t)
"""


def stepping_loop(transfers: int, components: int) -> str:
    """The text of the master's stepping loop for a system of that many transfers and
    components.

    Parameters
    ----------
    transfers : int
        Raw fmi2Get*/fmi2Set* calls (and buffer copies) per communication step.
    components : int
        fmi2DoStep calls per communication step.

    Returns
    -------
    str
        Source text defining ``take_steps(master, observers, steps, start, h, every, poll,
        terms)``; it reads the globals c_double and c_int when there are components.
    """
    names = [f"f{i}, c{i}, refs{i}, n{i}, values{i}, name{i}" for i in range(transfers)]
    names += [f"do_step{i}, s{i}, stepper{i}" for i in range(components)]
    with_components = components > 0
    return _STEPS.format(
        names=", ".join(names), step_arguments=_STEP_ARGUMENTS if with_components else "",
        transfers="".join(_TRANSFER.format(i=i) for i in range(transfers)),
        do_steps=(_NOW if with_components else "")
        + "".join(_DO_STEP.format(i=i) for i in range(components)))
