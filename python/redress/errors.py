"""Typed exceptions raised by redress.

Every error a user can cause (bad files, bad arrays, bad options) surfaces as a
subclass of :class:`RedressError`. The native core reports problems through one
error path (``redress._core.CoreError`` carrying a ``kind``); :func:`from_core`
maps it to the classes below in one place.
"""

from __future__ import annotations

__all__ = [
    "RedressError",
    "MeshFormatError",
    "InvalidMeshError",
    "MeshMismatchError",
    "InvalidOptionError",
    "from_core",
]


class RedressError(ValueError):
    """Base class of every error redress raises on bad input."""


class MeshFormatError(RedressError):
    """A mesh or frame file is missing, unreadable or malformed."""


class InvalidMeshError(RedressError):
    """A mesh is empty, holds NaN/inf, has out-of-range or degenerate faces."""


class MeshMismatchError(RedressError):
    """Two meshes that must share topology (rest and posed body) do not."""


class InvalidOptionError(RedressError):
    """An option is out of its valid range or of the wrong type."""


_KIND_TO_CLASS: dict[str, type[RedressError]] = {
    "invalid_mesh": InvalidMeshError,
    "mismatch": MeshMismatchError,
    "invalid_option": InvalidOptionError,
}


def from_core(exc: BaseException) -> RedressError:
    """Map a ``redress._core.CoreError`` to the matching :class:`RedressError`.

    The core formats its message as ``"<kind>: <text>"``.
    """
    text = str(exc)
    kind, _, message = text.partition(": ")
    cls = _KIND_TO_CLASS.get(kind, RedressError)
    return cls(message if kind in _KIND_TO_CLASS else text)
