"""An independent distributed drill string, for checking drillscope's reduction on a log it
did not make (issue 15, "against an independent distributed-string model").

Nothing here comes from drillscope.sim or drillscope.string: the string is a finite-
difference torsional wave equation of its own, with its own damping, bit friction law,
top-drive controller and time stepping.

* **String.** 5-inch drill pipe (od 0.127 m, id 0.1086 m) over 230 m of 6¾-inch collars
  (od 0.1715 m, id 0.0714 m), steel G = 79.3 GPa, ρ = 7850 kg/m³, mud 1200 kg/m³ in the
  bore rotating with the pipe. Each section is cut into equal elements (:data:`PIPE_ELEMENTS`
  over the pipe, :data:`BHA_ELEMENTS` over the collars: 180 in all); node inertias are half
  of each adjacent element's (the lumped-mass form of ``j θ_tt = (GIp θ_x)_x``). The pipe's
  elements stretch with the depth (the collars stay 230 m), so the node angles are carried
  as the bit drills: no restart, no re-meshing.
* **Damping** (not drillscope's stiffness-proportional one): viscous drag of the mud on
  the outside of every element, ``c = α·j`` per metre with :data:`MUD_DRAG` α (first-mode
  damping ratio α/2ω₁, 3 % at 1,200 m to 7 % at 3,600 m), a small material damping
  (:data:`MATERIAL_DAMPING` s times each element's stiffness, for the highest modes), the
  top drive's bearing (:data:`TOP_DRIVE_DAMPING`) and the mud at the bit
  (:data:`BIT_MUD_DAMPING`).
* **Bit friction**: velocity weakening, ``T = W·R·(μc + (μs − μc)·exp(−|ω|/ωs))``
  (:data:`FRICTION`), not the paper's law. The stick is solved implicitly each step (the
  bit node is held where the other torques on it are below the static friction), so the
  stick is exact and does not chatter.
* **Top drive**: inertia 2,900 kg·m², PI on speed (gains of a field controller, limit and
  anti-windup), setpoint ramped at the starts and ends of rotation.
* **Schedule** (:data:`STAGES`): on bottom at 1,200, 2,000, 2,800 and 3,600 m, drilling
  :data:`ROP` m/s for :data:`DRILL_S` s each (compressed in time); between stages a
  connection: bit lifted 2 m, rotation ramped down and the top drive held by its brake
  while the string is run to the next depth (the pipe elements stretched over 5 s at rest),
  then rotation ramped up off bottom and the bit set down.
* **Integration**: semi-implicit (symplectic) Euler at :data:`DT`, an eighth of the
  stability limit ``2/ω_max = dx/c`` of the shortest element (the pipe's 6 m at 1,200 m)
  or less, samples taken every 10 ms (100 Hz).

The log (:func:`field_csv`) is what a rig records: top-drive speed [rpm] and torque
[kN·m] with sensor noise, bit and hole depth [m], and the true bit speed in a column the
analysis does not read as a measurement (``TRUE_BIT_SPEED``). ``python
tests/distributed_string.py OUT.csv`` writes it.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from numba import njit

#: Steel and mud.
SHEAR_MODULUS, STEEL_DENSITY, MUD_DENSITY = 79.3e9, 7850.0, 1200.0  # Pa, kg/m³, kg/m³
#: Sections from the bit up: (length [m] or None to fill to the bit, od [m], id [m]).
BHA = (230.0, 0.1715, 0.0714)
PIPE = (None, 0.127, 0.1086)
BIT_DIAMETER = 0.2159  # m
TOP_DRIVE_INERTIA = 2900.0  # kg·m²
PIPE_ELEMENTS, BHA_ELEMENTS = 160, 20
#: Mass-proportional mud drag α [1/s]: drag per metre α·j, j the inertia per metre.
MUD_DRAG = 0.13
#: Material (stiffness-proportional) damping time [s].
MATERIAL_DAMPING = 1e-3
TOP_DRIVE_DAMPING = 300.0  # N·m·s/rad
BIT_MUD_DAMPING = 40.0  # N·m·s/rad
#: Bit friction: weight on bit [N], bit radius [m], μs, μc, ωs [rad/s].
FRICTION = (120e3, BIT_DIAMETER / 2, 0.80, 0.50, 3.0)
#: PI on the top-drive speed: setpoint [rad/s], kp [N·m·s/rad], ki [N·m/rad], limit [N·m].
CONTROLLER = (10.5, 2.0e4, 4.0e3, 1.0e5)
#: Bit depths [m] at the start of each drilling stage, the rate of penetration [m/s] and
#: how long each stage drills [s].
STAGES = (1200.0, 2000.0, 2800.0, 3600.0)
ROP = 0.4
DRILL_S = 110.0
#: Start-up off bottom [s] before the first stage; connection parts [s]: ramp down, held
#: (the string run to the next depth in the middle 5 s), ramp up off bottom.
STARTUP_S, RAMP_DOWN_S, HOLD_S, RAMP_UP_S = 20.0, 3.0, 17.0, 8.0
LIFT = 2.0  # m
DT = 2.5e-4  # s
RATE = 100.0  # Hz
#: Sensor noise (standard deviations): speed [rad/s], torque [N·m].
NOISE = (0.05, 500.0)


def _tube(od: float, id_: float) -> tuple[float, float]:
    """Torsional rigidity [N·m²] and inertia per metre [kg·m] of a tube with mud in its bore."""
    ip = math.pi / 32 * (od**4 - id_**4)
    return SHEAR_MODULUS * ip, STEEL_DENSITY * ip + MUD_DENSITY * math.pi / 32 * id_**4


def geometry_toml(torque_sensor: str | None = None) -> str:
    """The same string as a drillscope geometry file (what a drilling engineer would write),
    with ``torque_sensor`` in ``[rig]`` if given."""
    sensor = f"torque_sensor = \"{torque_sensor}\"\n" if torque_sensor else ""
    return (f"[rig]\ntop_drive_inertia = {TOP_DRIVE_INERTIA}\n{sensor}[mud]\ndensity = {MUD_DENSITY}\n"
            f"[bit]\ndiameter = {BIT_DIAMETER}\n"
            f"[[section]]\nname = \"collars\"\nlength = {BHA[0]}\nod = {BHA[1]}\nid = {BHA[2]}\n"
            f"[[section]]\nname = \"drill pipe\"\nod = {PIPE[1]}\nid = {PIPE[2]}\n")


@dataclass(frozen=True)
class Phase:
    """A part of the schedule: ``[t0, t1)`` [s], kind (``drill``, ``startup``, ``down``,
    ``hold``, ``up``) and the bit depth at its start and end [m]."""

    t0: float
    t1: float
    kind: str
    depth0: float
    depth1: float


def schedule() -> list[Phase]:
    """The phases of :data:`STAGES` (module notes)."""
    out, t = [Phase(0.0, STARTUP_S, "startup", STAGES[0], STAGES[0])], STARTUP_S
    for i, d in enumerate(STAGES):
        end = d + ROP * DRILL_S
        out.append(Phase(t, t + DRILL_S, "drill", d, end))
        t += DRILL_S
        if i + 1 < len(STAGES):
            nxt = STAGES[i + 1]
            out += [Phase(t, t + RAMP_DOWN_S, "down", end, end),
                    Phase(t + RAMP_DOWN_S, t + RAMP_DOWN_S + HOLD_S, "hold", end, nxt),
                    Phase(t + RAMP_DOWN_S + HOLD_S, t + RAMP_DOWN_S + HOLD_S + RAMP_UP_S, "up", nxt, nxt)]
            t += RAMP_DOWN_S + HOLD_S + RAMP_UP_S
    return out


@njit
def _run(theta, omega, k_pipe_per_len, k_bha, j_pipe, j_bha, n_pipe, n_bha, depth_at, mode_at, setpoint_at,
         steps_per_sample, dt, ctrl, fric, damp, out):  # pragma: no cover - compiled
    """Step the string sample by sample; ``out[:, s]`` gets top speed, motor torque, bit speed and
    the torque a torque sub between the top drive and the string reads."""
    n = n_pipe + n_bha  # elements; nodes 0 (top drive) .. n (bit)
    k = np.empty(n)
    c = np.empty(n)
    J = np.empty(n + 1)
    drag = np.empty(n + 1)
    torque = np.empty(n)
    integral = 0.0
    sp, kp, ki, limit = ctrl[0], ctrl[1], ctrl[2], ctrl[3]
    W, R, mus, muc, ws = fric[0], fric[1], fric[2], fric[3], fric[4]
    alpha, tau, c_td, c_bit, J_td, L_bha = damp[0], damp[1], damp[2], damp[3], damp[4], damp[5]
    dx_bha = L_bha / n_bha
    motor = 0.0
    sub = 0.0
    for s in range(depth_at.size):
        # the pipe's elements at this sample's bit depth
        dx_pipe = (depth_at[s] - L_bha) / n_pipe
        for e in range(n):
            if e < n_pipe:
                k[e] = k_pipe_per_len / dx_pipe
                je = j_pipe * dx_pipe
            else:
                k[e] = k_bha / dx_bha
                je = j_bha * dx_bha
            c[e] = tau * k[e]
            if e == 0:
                J[0] = J_td + je / 2
                drag[0] = alpha * je / 2 + c_td
            else:
                J[e] += je / 2
                drag[e] += alpha * je / 2
            J[e + 1] = je / 2
            drag[e + 1] = alpha * je / 2
        drag[n] += c_bit
        mode = mode_at[s]  # 0 drilling, 1 rotating off bottom, 2 held
        target = setpoint_at[s] * sp
        for _ in range(steps_per_sample):
            for e in range(n):
                torque[e] = k[e] * (theta[e] - theta[e + 1]) + c[e] * (omega[e] - omega[e + 1])
            # top drive
            if mode == 2:
                motor = torque[0] + drag[0] * omega[0]
                sub = torque[0]
                omega[0] = 0.0
            else:
                err = target - omega[0]
                u = kp * err + ki * integral
                if u > limit:
                    u = limit
                elif u < -limit:
                    u = -limit
                else:
                    integral += err * dt
                motor = u
                accel = (motor - torque[0] - drag[0] * omega[0]) / J[0]
                sub = motor - J_td * accel - c_td * omega[0]  # the drive's inertia and bearing above the sub
                omega[0] += dt * accel
            for i in range(1, n):
                omega[i] += dt * (torque[i - 1] - torque[i] - drag[i] * omega[i]) / J[i]
            # the bit: implicit stick and velocity-weakening slip
            free = omega[n] + dt * (torque[n - 1] - drag[n] * omega[n]) / J[n]
            if mode == 0:
                a = abs(omega[n])
                kinetic = W * R * (muc + (mus - muc) * math.exp(-a / ws))
                static = W * R * mus
                if abs(free) <= dt * static / J[n] and a < 1e-9 or abs(free) <= dt * kinetic / J[n]:
                    omega[n] = 0.0
                else:
                    omega[n] = free - math.copysign(dt * kinetic / J[n], free)
            else:
                omega[n] = free
            for i in range(n + 1):
                theta[i] += dt * omega[i]
        out[0, s] = omega[0]
        out[1, s] = motor
        out[2, s] = omega[n]
        out[3, s] = sub


def simulate(seed: int = 15, torque_sensor: str = "top_drive", setpoint: float | None = None,
             wob: float | None = None) -> dict[str, np.ndarray]:
    """Run the schedule; the log's columns in SI (time [s], surface speed [rad/s] and torque
    [N·m] with noise, bit and hole depth [m], true bit speed [rad/s], weight on bit [N] while
    drilling and 0 off bottom, phase kind code) and the phases. The torque is the top drive's
    own (``torque_sensor="top_drive"``) or a torque sub's at the top of the string
    (``"string"``). ``setpoint`` [rad/s] and ``wob`` [N] replace :data:`CONTROLLER`'s and
    :data:`FRICTION`'s."""
    ctrl, fric = np.array(CONTROLLER), np.array(FRICTION)
    if setpoint is not None:
        ctrl[0] = setpoint
    if wob is not None:
        fric[0] = wob
    phases = schedule()
    t = np.arange(0.0, phases[-1].t1, 1.0 / RATE)
    depth = np.empty(t.size)
    mode = np.empty(t.size, np.int64)
    setpoint = np.empty(t.size)
    lifted = np.zeros(t.size)
    hole = np.empty(t.size)
    drilled = STAGES[0]
    for p in phases:
        m = (t >= p.t0) & (t < p.t1)
        f = (t[m] - p.t0) / (p.t1 - p.t0)
        if p.kind == "drill":
            depth[m] = p.depth0 + (p.depth1 - p.depth0) * f
            hole[m] = depth[m]
            mode[m], setpoint[m] = 0, 1.0
            drilled = p.depth1
        elif p.kind == "hold":
            # the string run down in the middle 5 s, at rest (hole depth: the next stage's, the
            # section between drilled off the record, compressed in time)
            g = np.clip((t[m] - p.t0 - 0.5 * (p.t1 - p.t0 - 5.0)) / 5.0, 0.0, 1.0)
            depth[m] = p.depth0 - LIFT + (p.depth1 - p.depth0) * g
            hole[m] = np.where(g > 0, p.depth0 + (p.depth1 - p.depth0) * g, drilled)
            mode[m], setpoint[m] = 2, 0.0
            lifted[m] = LIFT
        else:
            depth[m] = p.depth0 - (LIFT if p.kind != "startup" else 0.0)
            hole[m] = p.depth0 if p.kind != "down" else drilled
            mode[m] = 1
            setpoint[m] = f if p.kind in ("startup", "up") else 1.0 - f
            if p.kind == "startup":
                setpoint[m] = np.minimum(1.0, 2.0 * f)
    depth_bit = depth  # the bit lifted 2 m at connections
    k_pipe, j_pipe = _tube(PIPE[1], PIPE[2])
    k_bha, j_bha = _tube(BHA[1], BHA[2])
    n = PIPE_ELEMENTS + BHA_ELEMENTS
    theta, omega = np.zeros(n + 1), np.zeros(n + 1)
    out = np.empty((4, t.size))
    steps = round(1.0 / (RATE * DT))
    _run(theta, omega, k_pipe, k_bha, j_pipe, j_bha, PIPE_ELEMENTS, BHA_ELEMENTS, depth_bit, mode, setpoint, steps,
         1.0 / (RATE * steps), ctrl, fric,
         np.array([MUD_DRAG, MATERIAL_DAMPING, TOP_DRIVE_DAMPING, BIT_MUD_DAMPING, TOP_DRIVE_INERTIA, BHA[0]]), out)
    rng = np.random.default_rng(seed)
    kinds = {"startup": 1, "drill": 0, "down": 2, "hold": 3, "up": 4}
    code = np.empty(t.size, np.int64)
    for p in phases:
        code[(t >= p.t0) & (t < p.t1)] = kinds[p.kind]
    return {"time": t, "surface_speed": out[0] + rng.normal(0.0, NOISE[0], t.size),
            "surface_torque": out[1 if torque_sensor == "top_drive" else 3] + rng.normal(0.0, NOISE[1], t.size),
            "bit_depth": depth_bit,
            "hole_depth": hole, "true_bit_speed": out[2], "true_surface_speed": out[0],
            "wob": np.where(code == 0, fric[0], 0.0), "phase": code}


def field_csv(columns: dict[str, np.ndarray], wob: bool = False) -> str:
    """The log as a rig's CSV export: rpm, kN·m, metres, 100 Hz; with ``wob`` a weight on bit
    column [kN] too."""
    rpm = 60.0 / (2 * math.pi)
    table = np.column_stack([columns["time"], columns["surface_speed"] * rpm, columns["surface_torque"] / 1e3,
                             columns["bit_depth"], columns["hole_depth"], columns["true_bit_speed"] * rpm,
                             *([columns["wob"] / 1e3] if wob else [])])
    head = ("TIME [s],TDRPM [rpm],TDTORQUE [kN.m],BITDEPTH [m],HOLEDEPTH [m],TRUE_BIT_SPEED [rpm]"
            + (",WOB [kN]" if wob else "") + "\n")
    return (head + "\n".join(",".join(f"{v:.6g}" if j else f"{v:.2f}" for j, v in enumerate(row)) for row in table)
            + "\n")


if __name__ == "__main__":  # pragma: no cover - a tool
    with open(sys.argv[1], "w", encoding="utf-8") as fh:
        fh.write(field_csv(simulate()))
