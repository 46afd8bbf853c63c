"""Pieces every torcs policy type shares: configs, encoders, networks, the actor, processors, feature cache."""
