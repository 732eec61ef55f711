import sys

from services.viewer.app import main

sys.exit(main())
