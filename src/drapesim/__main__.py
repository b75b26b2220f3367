"""``python -m drapesim`` runs the command-line interface."""

from drapesim.cli import main

main()
