"""The sweeps' name for the package's study runner (:mod:`rudderjax.app.runlog`), which moved into the package
so that ``rudderjax plan verify`` can use it; the sweep scripts import it from here as before."""

from rudderjax.app.runlog import RunLog, StudyError, add_study_arguments, cores, run_study  # noqa: F401
