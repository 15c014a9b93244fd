"""The error types of the whole project (user mistakes and runs that cannot go on); the CLI prints them as one line."""


class ConfigError(ValueError):
    """An invalid option value. ``str()`` names the option, the value given and what is allowed."""

    def __init__(self, option: str, value, allowed: str):
        self.option, self.value, self.allowed = option, value, allowed
        flag = "--" + option.replace("_", "-")
        super().__init__(f"{flag} {value!r} is not allowed: {allowed}")


class TrainingError(RuntimeError):
    """A run that cannot go on (a NaN/inf loss); the message says where it stopped and what was kept."""
