"""Command-line entry points: ``lila`` (sub-commands) and ``lila-run`` (a teleoperation session)."""
