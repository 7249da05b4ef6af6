"""Exception types the command line maps to exit codes (2 for configuration, 1 for runtime)."""


class LilaError(Exception):
    """A runtime failure with a message meant for the user, not a traceback."""


class ConfigError(LilaError):
    """A setup or argument problem; carries one line per problem, each naming its field path."""

    def __init__(self, problems: list[str] | str):
        self.problems = [problems] if isinstance(problems, str) else list(problems)
        super().__init__("; ".join(self.problems))
