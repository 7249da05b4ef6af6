"""The keyboard input: terminal keys (works over SSH and without X11)."""
