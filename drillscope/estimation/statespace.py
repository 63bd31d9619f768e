"""Linear estimator models in twist coordinates, derived from one parameter set.

Both models describe the torsional motion only, driven by the measured motor torque ``u``
[N·m] (the input) and the bit-rock torque ``T_b`` [N·m], which the estimator treats as the
persistent disturbance of the paper's eq (24): a random walk ``Ṫ_b = w``.

States are twists (differences of neighbouring angles) and speeds, so that speed and torque
alone give an observable model (the common rotation of the string is not observable from
speed, NOTES 6). When the log has a top-drive angle, the surface angle ``φr`` is appended
as a last state and measured.

``chain`` (eqs 2-7, torsional part, lateral motion and eccentric terms left out)::

    x = [φr−φp, φp−φc, φc−φb, φ̇r, φ̇p, φ̇c, φ̇b, T_b, Ṫ_b (, φr)]

Its bit-rock torque carries a drift: ``Ṫ_b = r + w``, ``ṙ = w_r`` (a random walk plus an
integrated one). While the bit sticks, the torque on it ramps up as the string winds; the
drift state follows such a ramp without asking the random walk to (docs/model.md, 12).

``reduced`` (the paper's eqs 17-26, J1 = Jr + Jp, J2 = Jc + Jb, series stiffness kT,
cT = 0.08 kT)::

    x = [φr−φb, φ̇r, φ̇b, T_b (, φr)]
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..string.params import DrillString
from ..string.reduced import reduced_model

__all__ = ["StateModel", "MODELS", "state_model", "unobservable_modes"]

MODELS = ("chain", "reduced")


@dataclass(frozen=True)
class StateModel:
    """A continuous-time linear model ``ẋ = A x + B u + G w``, ``y = C x + v``.

    Attributes
    ----------
    name : str
        ``chain`` or ``reduced``.
    states : tuple of str
        State names, in order.
    A, B : ndarray, shapes (n, n), (n, 1)
        Dynamics [1/s] and input matrix [per N·m·s].
    G : ndarray, shape (n,)
        Where the friction random walk ``w`` [N·m/s] enters (the friction state).
    rate : ndarray or None, shape (n,)
        Where the drift's random walk ``w_r`` [N·m/s²] enters (``chain`` only).
    C : ndarray, shape (m, n)
        Measurement rows, one per entry of ``measured``.
    measured : tuple of str
        Log roles of the measurements (``surface_speed``, then ``surface_angle`` if used).
    bit_speed, friction, twist : ndarray, shape (n,)
        Rows giving bit speed [rad/s], bit-rock torque [N·m] and total twist φr − φb [rad].
    stiffness : ndarray
        Spring stiffness [N·m/rad] of each twist state (for the initial state).
    """

    name: str
    states: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    rate: np.ndarray | None
    C: np.ndarray
    measured: tuple[str, ...]
    bit_speed: np.ndarray
    friction: np.ndarray
    twist: np.ndarray
    stiffness: np.ndarray

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    def noise_intensity(self, q: float, q_rate: float) -> np.ndarray:
        """Continuous process-noise intensity: ``q`` [N²·m²/s] on the friction random walk,
        ``q_rate`` [N²·m²/s³] on its drift (ignored by ``reduced``)."""
        Qc = q * np.outer(self.G, self.G)
        if self.rate is not None:
            Qc += q_rate * np.outer(self.rate, self.rate)
        return Qc

    def row(self, state: str) -> np.ndarray:
        """The unit row selecting ``state``."""
        e = np.zeros(self.n)
        e[self.states.index(state)] = 1.0
        return e


def _chain(s: DrillString) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    J = np.array([s.Jr, s.Jp, s.Jc, s.Jb])
    k = np.array([s.kp, s.kc, s.kb])
    c = np.array([s.cp, s.cc, s.cb])
    A = np.zeros((9, 9))
    for i in range(3):  # twist i = φ_i − φ_{i+1}
        A[i, 3 + i], A[i, 4 + i] = 1.0, -1.0
    for i in range(3):  # spring and damper i act between inertias i and i+1
        for sign, row in ((-1.0, 3 + i), (1.0, 4 + i)):
            A[row, i] += sign * k[i]
            A[row, 3 + i] += sign * c[i]
            A[row, 4 + i] -= sign * c[i]
    A[3, 3] -= s.cr  # top-drive bearing damping
    A[6, 6] -= s.cm  # mud damping on the bit
    A[6, 7] = -1.0  # bit-rock torque
    A[3:7] /= J[:, None]
    A[7, 8] = 1.0  # its drift
    B = np.zeros(9)
    B[3] = 1.0 / s.Jr
    names = ("twist_rp", "twist_pc", "twist_cb", "surface_speed", "pipe_speed", "collar_speed", "bit_speed", "friction",
             "friction_rate")
    return names, A, B


def _reduced(s: DrillString) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    r = reduced_model(s)
    # eq (20) in twist form: x = [φr − φb, φ̇r, φ̇b, x_dm]
    T = np.array([[1.0, -1.0, 0, 0, 0], [0, 0, 1.0, 0, 0], [0, 0, 0, 1.0, 0], [0, 0, 0, 0, 1.0]])
    Tinv = np.array([[1.0, 0, 0, 0], [0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    A = T @ r.A0 @ Tinv  # φb drops out: A0 depends on the angles through φr − φb only
    B = (T @ r.B0).ravel()
    return ("twist", "surface_speed", "bit_speed", "friction"), A, B


def state_model(string: DrillString, name: str = "chain", angle: bool = False) -> StateModel:
    """The estimator model ``name`` for ``string``.

    Parameters
    ----------
    string : DrillString
        Parameter set (the paper's appendix by default elsewhere).
    name : str
        ``chain`` or ``reduced``.
    angle : bool
        Append the surface angle state and measure it.
    """
    if name not in MODELS:
        raise ParameterError(f"unknown estimator model {name!r}; use one of {', '.join(MODELS)}.")
    names, A, B = (_chain if name == "chain" else _reduced)(string)
    n_twist = 3 if name == "chain" else 1
    if angle:
        A = np.pad(A, ((0, 1), (0, 1)))
        A[-1, names.index("surface_speed")] = 1.0
        B = np.append(B, 0.0)
        names = (*names, "surface_angle")
    n = A.shape[0]
    measured = ("surface_speed", "surface_angle") if angle else ("surface_speed",)
    C = np.zeros((len(measured), n))
    for i, role in enumerate(measured):
        C[i, names.index(role)] = 1.0
    unit = np.eye(n)
    stiffness = (np.array([string.kp, string.kc, string.kb]) if name == "chain"
                 else np.array([reduced_model(string).kT]))
    return StateModel(
        name=name,
        states=names,
        A=A,
        B=B[:, None],
        G=unit[names.index("friction")],
        rate=unit[names.index("friction_rate")] if "friction_rate" in names else None,
        C=C,
        measured=measured,
        bit_speed=unit[names.index("bit_speed")],
        friction=unit[names.index("friction")],
        twist=unit[:n_twist].sum(axis=0),
        stiffness=stiffness,
    )


def unobservable_modes(A: np.ndarray, C: np.ndarray, rtol: float = 1e-9) -> list[complex]:
    """Eigenvalues of ``A`` that the measurements ``C`` cannot see (PBH test).

    A mode ``λ`` is unobservable when ``[A − λI; C]`` loses rank. Rows are scaled to unit
    norm first: the model mixes stiffnesses of 1e2-1e3 with inverse inertias of 1e-4.
    """
    n = A.shape[0]
    out = []
    for lam in np.linalg.eigvals(A):
        M = np.vstack([A - lam * np.eye(n), C]).astype(complex)
        M /= np.maximum(np.linalg.norm(M, axis=1, keepdims=True), 1e-300)
        sv = np.linalg.svd(M, compute_uv=False)
        if sv[-1] <= rtol * sv[0]:
            out.append(complex(lam))
    return out
