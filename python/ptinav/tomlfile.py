"""Reading the project's TOML files (robot configurations, scenarios) so that whatever a
file holds ends in one clear reason, never in a traceback: text that is not UTF-8, a
byte order mark, nesting deeper than any real file needs, TOML syntax errors, files too
large to be a configuration.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Any, Dict, Union

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python < 3.11 only
    import tomli as tomllib

#: Largest file read [bytes]: far beyond any configuration or scenario (the bundled ones
#: are below 10 kB; 1000 features take about 100 kB), small enough to parse in a fraction
#: of a second.
MAX_FILE_BYTES = 256_000

#: Deepest nesting of arrays and inline tables accepted (the files use 2).
MAX_NESTING = 32


class TomlFileError(ValueError):
    """The file cannot be read as TOML; the message is the reason, one line."""


def read_text(path: Union[str, os.PathLike]) -> str:
    """The file's text, UTF-8 without a byte order mark.

    Raises
    ------
    FileNotFoundError
        No such file.
    TomlFileError
        Unreadable, too large, not UTF-8, or with a byte order mark.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise TomlFileError(f"{size} bytes, more than the {MAX_FILE_BYTES} a file may have")
        data = p.read_bytes()
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise TomlFileError(f"cannot read the file ({exc.strerror or exc})") from None
    return decode(data)


def decode(data: bytes) -> str:
    """``data`` as UTF-8 text (see :func:`read_text`)."""
    if data.startswith(b"\xef\xbb\xbf"):
        raise TomlFileError("starts with a UTF-8 byte order mark (BOM); save it as UTF-8 without one")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise TomlFileError("is UTF-16 text; TOML files must be UTF-8")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TomlFileError(
            f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
        ) from None


def _depth_ok(text: str) -> bool:
    """Whether brackets and braces outside strings and comments nest at most
    :data:`MAX_NESTING` deep (a cheap scan before the recursive parser sees the text)."""
    depth = 0
    quote = None
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if quote is not None:
            if c == "\\" and quote == '"':
                i += 2
                continue
            if c == quote:
                quote = None
            elif c == "\n" and quote in ('"', "'"):
                quote = None  # an unterminated string: the parser will say so
        elif c in "\"'":
            quote = c
        elif c == "#":
            j = text.find("\n", i)
            i = n if j < 0 else j
            continue
        elif c in "[{":
            depth += 1
            if depth > MAX_NESTING:
                return False
        elif c in "]}":
            depth = max(0, depth - 1)
        elif c == "\n":
            pass
        i += 1
    return True


def loads(text: str) -> Dict[str, Any]:
    """Parse TOML text.

    Raises
    ------
    TomlFileError
        Not valid TOML, or nested deeper than :data:`MAX_NESTING`.
    """
    if not _depth_ok(text):
        raise TomlFileError(f"nested more than {MAX_NESTING} levels deep")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TomlFileError(f"not valid TOML ({exc})") from None
    except RecursionError:  # pragma: no cover - the depth check comes first
        raise TomlFileError("nested too deeply") from None
