"""Thin script around :mod:`ghc_gym.training.train` (same options as ``ghc-gym train``)."""

import sys

from ghc_gym.training.train import main

if __name__ == "__main__":
    sys.exit(main())
