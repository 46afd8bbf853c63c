"""Rollouts past one machine on Ray (https://docs.ray.io): connecting to a cluster, a pool of actors
that survives lost workers and nodes, and the wire format of what crosses (safetensors and JSON only)."""
