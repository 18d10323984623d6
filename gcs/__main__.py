"""`python -m gcs`: the ground-station command line (gcs/app/cli.py)."""
import sys

from gcs.app.cli import main

sys.exit(main())
