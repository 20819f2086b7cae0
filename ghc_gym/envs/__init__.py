"""Gymnasium environments on MuJoCo (this layer owns the simulation; it builds no QP)."""

from ghc_gym.envs.simulation import Simulation  # noqa: F401

__all__ = ["Simulation"]
