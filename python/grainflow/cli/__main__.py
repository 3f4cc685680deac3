"""`python -m grainflow.cli ...` runs the command line."""

from . import main

main()
