"""`ddpg`: deep deterministic policy gradient (Lillicrap et al. 2016) on 29 SCR state variables, the brief's baseline."""
