"""Training and evaluation of priority policies: SB3 agents, CMA-ES profiles and the baselines.

``ghc-gym train`` / ``agents/train.py`` (:mod:`ghc_gym.training.train`), ``ghc-gym evaluate`` /
``agents/evaluate.py`` (:mod:`ghc_gym.training.evaluate`; where each policy plays:
:mod:`ghc_gym.training.play_setups`), policy specs and baseline policies
(:mod:`ghc_gym.training.policies`), CMA-ES over RBF priority profiles
(:mod:`ghc_gym.training.cmaes`) and learning curves (:mod:`ghc_gym.training.curves`). Needs
``pip install "ghc-gym[train]"``.
"""
