"""``python -m benchmarks.batch CONFIG.yaml [options]``: the same as ``tentacle bench``."""

import sys

from tentacle.benchmarks.batch.command import main

if __name__ == "__main__":
    sys.exit(main())
