"""The paper's reduced two-inertia torsional model, eqs (17)-(26).

Every matrix is derived from one :class:`~drillscope.string.params.DrillString`; nothing here is
typed in twice. State order of eq (20): ``x = [φr, φb, φ̇r, φ̇b]``; the augmented state of
eq (25) appends the persistent friction-disturbance state ``x_dm`` [N·m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .params import DrillString

__all__ = ["ReducedModel", "reduced_model", "CT_RATIO"]

#: The paper's damping rule for the reduced model, ``cT = 0.08·kT`` [s].
CT_RATIO = 0.08


@dataclass(frozen=True)
class ReducedModel:
    """Matrices of the reduced model.

    Attributes
    ----------
    J1, J2 : float
        Surface (``Jr + Jp``) and downhole (``Jc + Jb``) inertias [kg·m²].
    kT : float
        Series stiffness of kp, kc, kb [N·m/rad].
    cT : float
        Equivalent damping ``0.08·kT`` [N·m·s/rad].
    A_m, B_m, B_dm : ndarray
        Eqs (21)-(23), shapes (4, 4), (4, 1), (4, 1).
    A0, B0, C0, D0 : ndarray
        Augmented model of eqs (25)-(26), shapes (5, 5), (5, 1), (2, 5), (5, 1).
    """

    J1: float
    J2: float
    kT: float
    cT: float
    A_m: np.ndarray
    B_m: np.ndarray
    B_dm: np.ndarray
    A0: np.ndarray
    B0: np.ndarray
    C0: np.ndarray
    D0: np.ndarray


def reduced_model(string: DrillString) -> ReducedModel:
    """Derive the reduced model of eqs (17)-(26) from a parameter set."""
    J1 = string.Jr + string.Jp
    J2 = string.Jc + string.Jb
    kT = 1.0 / (1.0 / string.kp + 1.0 / string.kc + 1.0 / string.kb)
    cT = CT_RATIO * kT
    A_m = np.array(
        [
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-kT / J1, kT / J1, -cT / J1, cT / J1],
            [kT / J2, -kT / J2, cT / J2, -cT / J2],
        ]
    )
    B_m = np.array([[0.0], [0.0], [1.0 / J1], [0.0]])
    B_dm = np.array([[0.0], [0.0], [0.0], [-1.0 / J2]])
    A0 = np.zeros((5, 5))
    A0[:4, :4] = A_m
    A0[:4, 4:] = B_dm
    B0 = np.vstack([B_m, [[0.0]]])
    C0 = np.array([[1.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]])
    D0 = np.array([[0.0], [0.0], [0.0], [0.0], [1.0]])
    return ReducedModel(J1, J2, kT, cT, A_m, B_m, B_dm, A0, B0, C0, D0)
