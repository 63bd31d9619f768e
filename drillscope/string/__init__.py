"""The drill string: stage 2 of the data's path.

Drill-string and bit-friction parameters (:mod:`.params`), the paper's reduced model
(:mod:`.reduced`) and its controller design (:mod:`.design`), and the string built from its
geometry at a bit depth (:mod:`.geometry`).

Imports: :mod:`drillscope.io` and the package root's shared tools only.
"""
