"""The learners: PPO (Schulman et al. 2017), the GAIL discriminator (Ho & Ermon 2016), SDRL
(equation 4 of the paper), behaviour cloning and discrete SAC (Christodoulou 2019), with
their networks and buffers. The only torch users besides the checkpoint and CLI modules."""
