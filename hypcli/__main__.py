"""`python -m hypcli` runs the `hyp` command line."""

from hypcli.cli import main

main()
