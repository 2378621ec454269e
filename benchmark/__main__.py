"""``python -m benchmark`` is ``cuebench``."""

import sys

from benchmark.cli import main

sys.exit(main())
