"""ghc_gym: Gymnasium environments whose action is the task priorities of a GHC-controlled KUKA arm."""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["__version__"]
