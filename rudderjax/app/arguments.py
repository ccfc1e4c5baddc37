"""Command-line arguments: a parser whose errors are one line, checked numbers, and help without repeats.

- :class:`ArgumentParser`: argparse's parser, but a usage error is one line
  (``rudderjax forcemap: error: argument --delta-step: must be > 0, got '0' (rudderjax forcemap --help)``)
  with exit status 2; the subcommands' parsers inherit it.
- :func:`number`: an argparse ``type=`` that accepts only a finite number in a range (no ``nan``, no
  ``1_0``), e.g. ``add_argument("--delta-step", type=number(low=0, low_open=True))``.
- :class:`HelpFormatter`: shows ``(default: X)`` once, and only where there is a default to show.
"""

from __future__ import annotations

import argparse
import math
import re
import sys

__all__ = ["ArgumentParser", "HelpFormatter", "number", "print_warning_line"]

_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_INTEGER = re.compile(r"^[+-]?\d+$")


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser with a one-line error message (exit status 2) instead of usage plus message."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Adds ``(default: X)`` to an option's help unless the help already states it, the option is
    required, or there is nothing to show (None, False, an empty list)."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if (
            "default" in text.lower()
            or action.required
            or not action.option_strings
            or default is None
            or default is False
            or default == []
            or default is argparse.SUPPRESS
        ):
            return text
        if isinstance(default, (list, tuple)):
            return text + " (default: " + " ".join(str(d) for d in default).replace("%", "%%") + ")"
        return text + " (default: %(default)s)"


def number(*, integer: bool = False, low=None, high=None, low_open: bool = False, high_open: bool = False):
    """An argparse ``type=``: a finite number (an integer with ``integer=True``) within the given bounds.

    Text that is not a plain decimal number is refused (Python's ``float`` would read ``1_0`` as 10 and
    ``nan`` or ``inf`` as numbers).

    Args:
        integer: accept integers only (returns an int; else a float).
        low, high: bounds (None: none); low_open, high_open: exclude the bound itself.

    Returns:
        A callable for ``type=``; its error names the bound, e.g. "must be > 0, got '0'".
    """

    def parse(text: str):
        s = str(text).strip()
        pattern = _INTEGER if integer else _NUMBER
        if not pattern.match(s):
            what = "an integer" if integer else "a finite number"
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        value = int(s) if integer else float(s)
        if not integer and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
        if low is not None and (value <= low if low_open else value < low):
            raise argparse.ArgumentTypeError(f"must be {'>' if low_open else '>='} {low:g}, got {text!r}")
        if high is not None and (value >= high if high_open else value > high):
            raise argparse.ArgumentTypeError(f"must be {'<' if high_open else '<='} {high:g}, got {text!r}")
        return value

    parse.__name__ = "integer" if integer else "number"
    return parse


def print_warning_line(message, category, filename, lineno, file=None, line=None):
    """``warnings.showwarning`` for the command line: ``rudderjax: warning: MESSAGE`` on one line."""
    print(f"rudderjax: warning: {message}", file=sys.stderr if file is None else file)
