"""`torcs_bc`: behaviour cloning of the InfoGAIL policy network (the baseline and the initialisation)."""
