"""The one error type for bad input, and the readers every layer uses for a user's files.

:class:`TestbedError` is what every layer raises for input it refuses (a scenario, a study,
a thrust CSV, an identification log, an MCAP, a params.json, a flag value): its message is
one line naming the file and the field or row, and what is allowed. The command line turns
it into ``error: <message>`` and exit code 2 in one place (``testbed/cli.py``,
``_OneLineErrors``); the per-layer classes (ScenarioError, StudyError, InputError,
IdentifyError, ExcitationError, RegressionError, MapError, LogError, RenderInputError)
derive from it, so a caller may catch either. It is a ValueError, so code that caught
ValueError before still does.

:func:`read_text` reads a user's text file the same way everywhere: UTF-8 with or without
a byte-order mark, any line ends (LF, CRLF, CR), with or without a final newline; a missing
file, a folder, an unreadable file or a binary file (NUL bytes, not UTF-8) raise the
caller's error class naming the file.
"""

from __future__ import annotations

import re
from pathlib import Path


class TestbedError(ValueError):
    """Bad input: the message is one line naming the file and the field or row, and what is
    allowed. ``file`` and ``field`` (optional) repeat them for programs."""

    __test__ = False                      # not a pytest test class despite its name

    def __init__(self, message: str, *, file: str | Path | None = None, field: str | None = None) -> None:
        super().__init__(message)
        self.file = None if file is None else str(file)
        self.field = field

    def one_line(self) -> str:
        return one_line(str(self))


def one_line(text: str) -> str:
    """``text`` on one line: line breaks and runs of blanks become one space."""
    return re.sub(r"\s*[\r\n]+\s*", " ", str(text)).strip()


def read_bytes(path: str | Path, error: type[Exception] = TestbedError, what: str = "") -> bytes:
    """The bytes of a user's input file. Raises ``error`` naming the file for a missing file,
    a folder and a file that cannot be read. ``what`` names the expected kind in the message
    ("a scenario YAML")."""
    path = Path(path)
    kind = f"; expected {what}" if what else ""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise error(f"{path}: no such file{kind}") from None
    except IsADirectoryError:
        raise error(f"{path}: is a folder, not a file{kind}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_text(path: str | Path, error: type[Exception] = TestbedError, what: str = "") -> str:
    """The text of a user's input file (UTF-8, a BOM dropped, line ends normalised to \\n).

    Raises ``error`` naming the file as :func:`read_bytes` does, and for a binary file."""
    path = Path(path)
    kind = f"; expected {what}" if what else ""
    data = read_bytes(path, error, what)
    if b"\x00" in data:
        raise error(f"{path}: binary file (NUL bytes), not text{kind}")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}){kind}") from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def yaml_problem(exc: Exception) -> str:
    """One line for a PyYAML error: 'line L, column C: problem'."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    problem = getattr(exc, "problem", None) or getattr(exc, "context", None) or str(exc)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return one_line(f"{where}{problem}")


def parse_yaml(text: str, path: str | Path, error: type[Exception] = TestbedError) -> object:
    """``yaml.safe_load`` of the text of ``path``; invalid YAML raises ``error`` naming the
    file, line and column."""
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML: {yaml_problem(exc)}") from None


def load_yaml(path: str | Path, error: type[Exception] = TestbedError, what: str = "") -> object:
    """:func:`parse_yaml` of a user's file read through :func:`read_text`."""
    return parse_yaml(read_text(path, error, what), path, error)
