"""`python -m grainflow ...` runs the command line (as `python -m grainflow.cli`)."""

from .cli import main

main()
