import sys

from congviz.cli import main

sys.exit(main())
