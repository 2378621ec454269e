"""``python -m cueing_bench`` is ``cuebench``."""

import sys

from cueing_bench._entry import main

sys.exit(main())
