"""The ``millforce`` command line: one module per group of commands, one parser for ``--set``.

Imports whatever the command needs, lazily inside the command (start-up stays fast); nothing imports
``app.cli``.
"""
