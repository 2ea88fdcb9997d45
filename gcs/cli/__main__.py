"""``python -m gcs.cli ...``: the same as ``flysafe ...``."""

import sys

from gcs.cli import main

sys.exit(main())
