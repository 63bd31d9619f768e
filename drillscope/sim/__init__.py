"""The high-fidelity simulator: stage 3 beside the estimator.

The model of eqs (2)-(16) (:mod:`.model`), the bit friction (:mod:`.friction`), PI and LQG
controllers (:mod:`.controllers`), the compiled integrator (:mod:`.integrate`), scenarios and
presets (:mod:`.scenario`, ``presets/``), runs that make logs with ground truth
(:mod:`.simulate`) and the specification of sweeps over scenarios (:mod:`.sweep`).

Imports: :mod:`drillscope.string`, :mod:`drillscope.io` and the root's shared tools; never
the estimator (:mod:`drillscope.estimation.estimator`), the detector or anything above.
"""
