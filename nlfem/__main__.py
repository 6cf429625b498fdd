"""``python -m nlfem`` runs the ``nlfem`` command line (see :mod:`nlfem.cli`)."""
import sys

from .cli import main

sys.exit(main())
