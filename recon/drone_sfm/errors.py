"""Errors the user can act on: each names the file or option at fault and says how to fix it."""


class ReconError(Exception):
    """A failure of the reconstruction stage that the user can fix.

    `code` is a stable machine-readable name, `hint` says what to do.
    """

    def __init__(self, code: str, message: str, hint: str = "", path: str | None = None):
        super().__init__(message)
        self.code = code
        self.message = message
        self.hint = hint
        self.path = path

    def to_dict(self) -> dict:
        return {"code": self.code, "message": self.message, "hint": self.hint, "path": self.path}

    def __str__(self) -> str:
        return f"{self.message}" + (f" ({self.hint})" if self.hint else "")
