"""The errors pipelines raise for inputs a user can fix."""


class SettingError(ValueError):
    """A pipeline setting outside its range.

    **Attributes:** ``parameter``: the argument's name (``"threshold_px"``, ``"scale"``, …); ``reason``:
    what was expected and what was given. The message is ``"<parameter>: <reason>"``.
    """

    def __init__(self, parameter: str, reason: str):
        self.parameter, self.reason = parameter, reason
        super().__init__(f"{parameter}: {reason}")
