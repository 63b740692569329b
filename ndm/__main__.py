"""``python -m ndm`` runs the command line."""
import sys

from ndm.cli import main

sys.exit(main())
