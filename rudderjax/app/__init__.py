"""The application layer: the command line, sweep files, case runners, report writers and plots.

Physics modules (everything outside ``rudderjax.app``) never write files or touch matplotlib; the
modules here do, and they only call the library's public functions.
"""
