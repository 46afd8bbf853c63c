"""Policy evaluation: drive a trained policy on held-out seeds for each latent code and score it.

The top floor of the package: it loads checkpoints through LeRobot, drives them in the env with the
online loop's observation mapping (`training.rollout`, `training.factory`), drives the scripted
experts for labelled pairs, and reads each episode's judgement from the env (`torcs_lerobot.episodes`
decides what an episode means). `torcs-eval` (eval_cli) is its command line.
"""
