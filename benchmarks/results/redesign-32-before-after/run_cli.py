"""The CLI with a fixed history time stamp (the only wall-clock time it writes), for byte comparisons."""

import sys

import rudderjax.app.cli as cli

_real = cli._history
cli._history = lambda argv: "2026-12-25T12:00:00Z: " + _real(argv).split(": ", 1)[1]
sys.exit(cli.main(sys.argv[1:]))
