"""Simulated-user studies: the `lila study` command, its metrics and pictures."""
