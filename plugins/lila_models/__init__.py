"""The three models of the paper — LILA, no-language latent actions, imitation — and their vectorised training."""
