"""Controller and estimator design on the reduced model (section 3 of the paper).

Uses python-control: the LQR of eq (31) and the Kalman estimator gain of eqs (27)-(28).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .reduced import ReducedModel

__all__ = ["Design", "design", "PAPER_QC", "PAPER_RC", "PAPER_QN", "PAPER_RN"]

#: The paper's LQR weights, section 4.
PAPER_QC = (200.0, 200.0, 300.0, 300.0)
PAPER_RC = 0.01
#: The paper's Kalman weights: Q on the disturbance noise w, R on (φr, φ̇r).
PAPER_QN = 35.0
PAPER_RN = (1e-5, 1e-5)


@dataclass(frozen=True)
class Design:
    """The LQG design of the paper.

    Attributes
    ----------
    K : ndarray, shape (4,)
        LQR gains ``[k1, k2, k3, k4]`` of control law (30) [N·m/rad, N·m/rad, N·m·s/rad,
        N·m·s/rad].
    controller_poles : ndarray
        Closed-loop poles of ``A_m - B_m K`` [1/s].
    L : ndarray, shape (5, 2)
        Kalman gain of eq (27).
    estimator_poles : ndarray
        Poles of ``A0 - L C0`` [1/s].
    controllable, observable : bool
        Rank tests of (A_m, B_m) and (A0, C0).
    """

    K: np.ndarray
    controller_poles: np.ndarray
    L: np.ndarray
    estimator_poles: np.ndarray
    controllable: bool
    observable: bool


def design(
    model: ReducedModel,
    Qc: tuple[float, ...] = PAPER_QC,
    Rc: float = PAPER_RC,
    Qn: float = PAPER_QN,
    Rn: tuple[float, float] = PAPER_RN,
) -> Design:
    """LQR gains (eq 31) and Kalman gain (eqs 27-28) for the reduced model.

    Parameters
    ----------
    model : ReducedModel
        From :func:`drillscope.string.reduced.reduced_model`.
    Qc, Rc : weights of the LQR cost (29), diagonal of Qc and scalar Rc.
    Qn, Rn : weights of the Kalman design, scalar Q and diagonal of R.
    """
    import control  # heavy import, only where needed

    K, _, cpoles = control.lqr(model.A_m, model.B_m, np.diag(Qc), Rc)
    L, _, epoles = control.lqe(model.A0, model.D0, model.C0, Qn, np.diag(Rn))
    ctrb = np.linalg.matrix_rank(control.ctrb(model.A_m, model.B_m))
    obsv = np.linalg.matrix_rank(control.obsv(model.A0, model.C0))
    return Design(
        K=np.asarray(K).ravel(),
        controller_poles=np.asarray(cpoles),
        L=np.asarray(L),
        estimator_poles=np.asarray(epoles),
        controllable=bool(ctrb == model.A_m.shape[0]),
        observable=bool(obsv == model.A0.shape[0]),
    )
