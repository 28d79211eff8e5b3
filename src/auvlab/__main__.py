"""``python -m auvlab`` is the ``auvlab`` command."""

from auvlab.cli import main

main()
