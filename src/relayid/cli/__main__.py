"""``python -m relayid.cli``: the ``relayid`` command."""

import sys

from . import main

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
