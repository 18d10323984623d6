"""`python -m sitl`: the SITL command line (sitl/app/main.py)."""
import sys

from sitl.app.main import main

sys.exit(main())
