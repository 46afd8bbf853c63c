"""Online training of the InfoGAIL family (`torcs-train`): rollouts, buffers, GAE, TRPO/PPO, the reward.

The networks and their losses live in the policies (`lerobot_policy_torcs`); this package owns what
happens between them: collecting paths in the env, sampling expert batches, the reward, the
advantage estimate and the policy-gradient step (InfoGAIL: Li, Song, Ermon 2017).
"""
