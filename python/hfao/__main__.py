"""`python -m hfao`: the command line, as `hfao`."""

from hfao.cli import main

main()
