"""`causal_infogail`: InfoGAIL with sub-task codes c_t that follow c_{t-1} (Directed-InfoGAIL, Sharma et al. 2019)."""
