"""``python -m activeslam``: the Hydra app (see :mod:`activeslam.app`)."""

from activeslam.app import main

if __name__ == "__main__":
    main()
