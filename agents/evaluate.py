"""Thin script around :mod:`ghc_gym.training.evaluate` (same options as ``ghc-gym evaluate``)."""

import sys

from ghc_gym.training.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
