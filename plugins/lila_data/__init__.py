"""Datasets for the method: `lila demos` (scripted demonstrations through the control loop) and `lila import-lila`."""
