"""Recorded runs: the runs directory and its index, the writer of one run folder, the live recorder
that copies every sample of the loop's ring to disk, the report (figures and metrics tables) and the
parameter sweep.

Imports ``controller`` and ``app.live`` (the ring's channels, the loop it records); never ``app.api``.
"""
