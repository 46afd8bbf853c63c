"""`infogail`: GAIL with a latent code and a posterior Q(c | s, a) (Li, Song, Ermon 2017)."""
