"""The simulated user: an input device that plays a person working toward the scene's subgoals."""
