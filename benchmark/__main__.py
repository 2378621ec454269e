"""``python -m benchmark`` is ``cuebench``."""

import sys

from benchmark._entry import main

sys.exit(main())
