"""The instructor's ``course`` command (:mod:`robotsense.course.cli`), thin over nbgrader.

- :mod:`.layout`: the course directory, its nbgrader configuration and gradebook, and the
  one place nbgrader is started (``python -m nbgrader`` with the environment's ``bin``
  first on PATH, so that nbgrader finds ``alembic`` and the kernel).
- :mod:`.collect`: the naming rule for downloaded submissions and their filing into
  ``submitted/`` with backups.
- :mod:`.steps`: release (student versions and zips), grade (autograde with a summary),
  feedback and the CSV export of the gradebook.
- :mod:`.autograde`: the worker process that autogrades student after student, with a time
  limit per student (the one process that runs students' code).
- :mod:`.hidden`: the feedback preprocessor that keeps hidden tests out of the feedback.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

# jsonschema (under nbformat) imports rfc3987_syntax when it is installed, to check the
# "iri" string formats, and that compiles 38 grammars at import: 1.5 s per `course` process
# on a quiet machine, up to 7 s on a loaded one. No schema that nbformat or nbgrader checks
# uses those formats; without the module jsonschema skips them.
sys.modules.setdefault("rfc3987_syntax", None)  # type: ignore[arg-type]  # None blocks an import


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``course`` command line (see :func:`robotsense.course.cli.main`)."""
    from .cli import main as _main

    return _main(argv)


__all__ = ["main"]
