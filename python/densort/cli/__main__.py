"""``python -m densort.cli``: the ``densort`` command."""

import sys

from densort.cli import main

sys.exit(main())
