"""The project's exception types.

Every bad input at a public boundary raises :class:`InputError` (a ``ValueError``), naming the
file, the field and the allowed range. The CLI prints such errors as one line and exits with 2.
"""

from __future__ import annotations


class RoughnavError(Exception):
    """Base class of every error the project raises on purpose."""


class InputError(RoughnavError, ValueError):
    """A file, an argument or a field holds a value outside its allowed range."""


class FormatError(InputError):
    """A file is not of the expected format, or carries an unknown format version."""


class NoPathError(RoughnavError):
    """No path of finite cost joins the start and the goal on the given cost grid."""
