"""One error type for bad user input.

Every problem with a file a user brings (model YAML, stiffness CSV, dataset, AT2 record,
parameter spec) is raised as :class:`InputError`, whose message is one line:
``FILE: FIELD: problem``.  The command-line tool prints that line and exits with status 2.
"""
from __future__ import annotations

import os


class InputError(ValueError):
    """Bad input: names the file, the field and the problem, on one line."""

    def __init__(self, file: str | os.PathLike | None, field: str | None, problem: str):
        self.file = str(file) if file is not None else None
        self.field = field
        self.problem = problem
        parts = [p for p in (self.file, field) if p]
        super().__init__(": ".join(parts + [problem]).replace("\n", " "))

    def __reduce__(self):  # picklable across worker processes
        return (InputError, (self.file, self.field, self.problem))
