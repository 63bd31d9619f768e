"""The pipeline: read, estimate, detect, write; one log or many.

One log analysed and written (:mod:`.analysis`, :mod:`.outputs`), long logs in bounded memory
(:mod:`.longlog`), many logs on a pool or a Dask cluster (:mod:`.pool`, :mod:`.fleet`),
validation against simulated ground truth (:mod:`.validation`) and simulator sweeps run and
mapped (:mod:`.sweep`, :mod:`.sweepmap`).

Imports: everything below it (viewer, report, detect, estimation, sim, string, io, the
root's shared tools); nothing imports the pipeline but the command line.
"""
