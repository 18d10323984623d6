import sys

from sitl.app.main import main

sys.exit(main())
