"""``python -m congviz.cli`` (as ``python -m congviz`` and the ``congviz`` script)."""

import sys

from congviz.cli import main

sys.exit(main())
