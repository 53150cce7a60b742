"""``python -m surfopt`` is the ``surfopt`` command."""

from .cli import main

main()
