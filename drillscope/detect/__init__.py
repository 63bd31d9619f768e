"""Detection: stage 4 of the data's path.

Stick-slip windows, severity, periods and events (:mod:`.windows`, its compiled passes over
many windows at once in :mod:`.kernels`), small measurements on
signals (:mod:`.metrics`), rig states per sample (:mod:`.rigstate`), depth tracked from the
block (:mod:`.blockdepth`) and results per stand and per depth interval with MSE
(:mod:`.stands`).

Imports: :mod:`drillscope.estimation.estimator`, :mod:`drillscope.sim` (for types only where
needed), :mod:`drillscope.string`, :mod:`drillscope.io` and the root's shared tools; never
the report, the viewer or the pipeline.
"""
