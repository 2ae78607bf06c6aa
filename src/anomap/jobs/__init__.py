"""The jobs: one module per command (``jobs/align.py`` is ``anomap align``, ...).

Each module has ``run_<job>(...) -> Result``, and each Result has ``.text()`` (what the command
prints) and ``.to_json()`` (what ``--json`` prints). The CLI parses, calls one job and prints.
Jobs import the stages (and ``io``, ``config``, ``core``), never the CLI.
"""
