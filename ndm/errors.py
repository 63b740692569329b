"""The one exception type for bad input: it names the file, the subject, the problem and the fix."""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """Bad input data. ``str(err)`` is a single line fit for a log or a QC table."""

    def __init__(self, path: str | Path | None, problem: str, fix: str = "", subject: str | None = None):
        self.path = None if path is None else str(path)
        self.problem = problem
        self.fix = fix
        self.subject = subject
        super().__init__(self.one_line())

    def one_line(self) -> str:
        where = []
        if self.path:
            where.append(self.path)
        if self.subject:
            where.append(f"subject {self.subject}")
        head = f"{' ('.join(where)}{')' if len(where) > 1 else ''}: " if where else ""
        tail = f"; {self.fix}" if self.fix else ""
        return f"{head}{self.problem}{tail}".replace("\n", " ")

    def for_subject(self, subject: str) -> "InputError":
        """The same error, tagged with the subject it belongs to."""
        return InputError(self.path, self.problem, self.fix, subject)
