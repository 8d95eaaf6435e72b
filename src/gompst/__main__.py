"""``python -m gompst``: the ``gompst`` command (e.g. for ``python -X importtime -m gompst``)."""

import sys

from gompst.cli import main

sys.exit(main())
