"""CAN-bus input (python-can): wheelchair joysticks and other devices that report over a CAN bus."""
