"""Learned controllers: LILA and no-language latent actions (joystick -> decoder), and imitation learning."""
