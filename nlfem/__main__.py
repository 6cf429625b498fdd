"""``python -m nlfem`` runs the ``nlfem`` command line (see :mod:`nlfem.app.cli`)."""
import sys

from .app.cli import main

sys.exit(main())
