"""Thin script around :mod:`ghc_gym.training.curves` (same options as ``ghc-gym curves``)."""

import sys

from ghc_gym.training.curves import main

if __name__ == "__main__":
    sys.exit(main())
