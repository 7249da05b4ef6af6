"""Sip-and-puff input: a pressure signal (or sip/puff switches) decoded into soft and hard sips and puffs."""
