"""`gail`: generative adversarial imitation (Ho & Ermon 2016) with a WGAN critic, on the InfoGAIL networks."""
