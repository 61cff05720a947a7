"""``python -m meshmap``: the same as the ``meshmap`` command."""

import sys

from meshmap.cli.main import main

sys.exit(main())
