"""``python -m activeslam``: the Hydra app (see :mod:`activeslam.experiments.app`)."""

from activeslam.experiments.app import main

if __name__ == "__main__":
    main()
