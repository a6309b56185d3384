"""``python -m activeslam.report DIR``: the command line of :mod:`activeslam.reporting.report`."""

import sys

from activeslam.reporting.report import main

if __name__ == "__main__":
    sys.exit(main())
