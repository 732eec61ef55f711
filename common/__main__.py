"""``python -m common`` is the router command."""

import sys

from common.router import main

sys.exit(main())
