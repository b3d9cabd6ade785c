"""``python -m lmpflow`` = the ``lmpflow`` command (used by sweeps to start isolated runs)."""

from lmpflow.cli import main

main()
