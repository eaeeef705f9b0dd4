"""``python -m benchmarks.batch CONFIG.yaml [options]``: the same as ``tentacle bench``."""

import sys

from tentacle.cli import main

if __name__ == "__main__":
    sys.exit(main(["bench", *sys.argv[1:]]))
