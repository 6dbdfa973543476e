"""The live loop: the thread that steps the simulator in real time (pacing, the command queue, the run
state, fault handling), its health figures, its event log and alarms, the telemetry ring buffer and the
thread's scheduling priority.

Imports ``controller`` and the standard library only; nothing here knows about HTTP, files or viser.
"""
