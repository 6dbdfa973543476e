"""Recorded runs: the runs directory and its index (``index``), the files of a run folder (``files``),
the store that lists and reads runs (``store``) and recovers interrupted ones (``recovery``), the writer
of one run folder, the live recorder that copies every sample of the loop's ring to disk, the report
(figures and metrics tables) and the parameter sweep, whose runs go to worker processes by ``tasks``.

Imports ``controller`` and ``app.live`` (the ring's channels, the loop it records); never ``app.api``.
"""
