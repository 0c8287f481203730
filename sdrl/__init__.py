"""Learners for the warehouse: SDRL (GAIL supervision + PPO) and its baselines.

SDRL follows the paper's Algorithm 1: a GAIL discriminator (Ho & Ermon 2016) gives an
internal reward that is mixed with the environment's reward (equation 4) and optimised by
PPO (Schulman et al. 2017). Baselines: PPO, GAIL, behaviour cloning and discrete SAC
(Christodoulou 2019). ``python -m sdrl.train`` trains, ``python -m sdrl.evaluate`` evaluates;
this package is the only one that imports torch.
"""
