"""Scripted test sessions: the session file format, the expectations judged over time windows, the
runner (headless or against a live server through ``app.client``) and its JUnit report; the shipped
example sessions are in ``examples/``.

Imports ``controller``, ``app.runs`` (to record what ran) and ``app.client``; never ``app.api``.
"""
