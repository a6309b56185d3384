"""``python -m activeslam.collect DIR``: the command line of
:mod:`activeslam.experiments.collect`.
"""

import sys

from activeslam.experiments.collect import main

if __name__ == "__main__":
    sys.exit(main())
