"""The estimator: stage 3 of the data's path.

Linear estimator models in twist coordinates (:mod:`.statespace`), their exact
discretisation (:mod:`.discretize`), the compiled Kalman filter and RTS smoother
(:mod:`.kalman`), sensor noise measured on a log (:mod:`.sensornoise`), the pipeline that
turns a log into estimates (:mod:`.estimator`, whose ``estimate`` is ``drillscope.estimate``,
with the string rebuilt along the bit depth), the check that the model fits the log
(:mod:`.fit`) and the string identified from the log by maximum likelihood (:mod:`.identify`).

Named ``estimation`` rather than ``estimate``: ``drillscope.estimate`` is the public
function, and a subpackage of that name would replace it as an attribute of
``drillscope`` as soon as it is imported.

Imports: :mod:`drillscope.string`, :mod:`drillscope.io` and the root's shared tools; never
the simulator (:mod:`drillscope.sim`), the detector or anything above.
"""
