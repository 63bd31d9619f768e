"""The drill string: stage 2 of the data's path.

Drill-string and bit-friction parameters (:mod:`.params`), the paper's reduced model
(:mod:`.reduced`) and its controller design (:mod:`.design`), and the string built from its
geometry (:mod:`.geometry`, where present).

Imports: :mod:`drillscope.io` and the package root's shared tools only.
"""
