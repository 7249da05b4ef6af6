"""Joystick input: the Linux joystick event stream, or SDL (pygame) joysticks and gamepads."""
