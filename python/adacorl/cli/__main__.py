"""``python -m adacorl.cli``: the same as the ``adacorl`` command."""

from . import main

main()
