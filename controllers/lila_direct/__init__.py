"""The direct controller: input axes are joint velocities, for robots whose action space matches the input."""
