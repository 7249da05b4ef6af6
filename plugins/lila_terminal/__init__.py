"""The terminal display: a person's session in the terminal (key banner, live status line, change lines)."""
