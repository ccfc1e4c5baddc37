"""The study runner: many fits, each a task on Dask distributed, kept in a resumable run log (the sweeps and
``rudderjax plan verify`` use it).

A study is a list of task specs (JSON-able dicts, e.g. ``{"effect": "eta_free", "amplitude": 0.5,
"seed": 11}``) and a function ``run(spec) -> dict`` that makes one fit and returns a JSON-able result.
:func:`run_study` skips the specs already in ``DIR/runs.jsonl`` and runs the rest:

* on a Dask ``LocalCluster`` on this machine (default): ``workers`` processes of one thread each
  (default: one per CPU core), each worker's XLA on one thread (:data:`WORKER_ENV`; flags in the
  environment's ``XLA_FLAGS`` come after them, and win);
* on an existing cluster, ``scheduler="tcp://host:8786"`` (its workers need rudderjax, and what a task
  imports: the controls, the checkout's ``benchmarks/`` on their ``PYTHONPATH``; ``run`` defined in the
  script itself and this module's task wrapper travel by value);
* in this process, one task after another, without Dask (``workers=0``: for debugging, and the baseline).

Each result is appended to the log as it completes, by this (the client) process only, so that the log is
never written concurrently and an interrupted study resumes with its finished tasks kept. A progress line
per task gives done/total, the elapsed time and an estimate of the time left. Ctrl-C ends the study with
one line saying how to resume; a failing task stops it with a :class:`StudyError` naming the task's spec.
Every task runs in float64 (``jax_enable_x64``), as the sweeps always did, with the command line's
persistent compilation cache (:mod:`rudderjax.app.compilation_cache`; ``RUDDERJAX_NO_CACHE=1`` turns it
off): a worker loads the programs another worker, or an earlier run of the study, compiled.

Dask distributed is needed only for ``workers >= 1``: ``pip install "rudderjax[studies]"``.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import time
import warnings
from collections.abc import Callable
from pathlib import Path

__all__ = ["RunLog", "StudyError", "WORKER_ENV", "add_study_arguments", "run_study", "freeze", "cores"]

# XLA on one thread in each worker, so that W workers on W cores do not start W pools of W threads each
# (no difference was measurable on the shared 2-core machine: docs/performance.md, "Studies on Dask").
# OMP/MKL/OpenBLAS threads are 1 in Dask's worker processes already (`distributed.nanny.pre-spawn-environ`).
WORKER_ENV = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false"}


class RunLog:
    """Finished runs of a sweep in ``folder/runs.jsonl`` (the folder made if missing): ``runs`` those
    read back, :meth:`add` appends one (written at once, so that an interrupted sweep resumes)."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "runs.jsonl"
        self.runs = [json.loads(x) for x in self.path.read_text().splitlines()] if self.path.exists() else []

    def add(self, run: dict) -> None:
        line = json.dumps(run)  # before appending: a result that is not JSON-able leaves the log as it was
        self.runs.append(run)
        with self.path.open("a") as fh:
            fh.write(line + "\n")

    def find(self, spec: dict) -> dict | None:
        """The run of task ``spec`` (the first whose fields equal the spec's), or None."""
        key = freeze(spec)
        return next((r for r in self.runs if freeze({k: r.get(k) for k in spec}) == key), None)


class StudyError(RuntimeError):
    """A task of a study failed; ``spec`` is its spec (the finished tasks are kept in the log)."""

    def __init__(self, message: str, spec: dict):
        super().__init__(message)
        self.spec = spec


def freeze(x):
    """A hashable form of a JSON value that compares as the value does (1 == 1.0, lists as tuples)."""
    if isinstance(x, dict):
        return tuple(sorted((k, freeze(v)) for k, v in x.items()))
    if isinstance(x, list | tuple):
        return tuple(freeze(v) for v in x)
    return x


def _task(run: Callable, spec: dict):
    """One task, where it runs (a worker, or this process): float64 as the sweeps, the compilation cache of
    the command line (the workers share what each compiled), the result and its seconds."""
    import jax

    from .compilation_cache import enable_compilation_cache

    jax.config.update("jax_enable_x64", True)
    enable_compilation_cache()
    # Two workers compiling one program at once: one may read the other's cache entry half written
    # (JAX writes it in place); JAX then compiles the program itself, and says so in this warning.
    warnings.filterwarnings("ignore", message="Error reading persistent compilation cache entry")
    t = time.perf_counter()
    result = run(spec)
    return result, time.perf_counter() - t


def _duration(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def add_study_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers W`` (0: in this process, without Dask), ``--serial`` (= ``--workers 0``), ``--scheduler ADDRESS``."""
    g = parser.add_argument_group("where the tasks run (Dask distributed)")
    g.add_argument("--workers", type=int, default=None, help="LocalCluster workers (default: CPU cores); 0: in this process")
    g.add_argument("--serial", action="store_const", const=0, dest="workers", help="the same as --workers 0")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use the existing Dask cluster of this scheduler")


def cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def run_study(
    tasks: list[dict],
    run: Callable[[dict], dict],
    log: RunLog,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    describe: Callable[[dict], str] | None = None,
    resume_hint: str = "run the same command again",
) -> list[dict]:
    """Run the tasks not yet in ``log``, append each result to it as it completes, and return the runs of all tasks.

    Args:
        tasks: the task specs (JSON-able dicts); a run in the log whose fields equal a spec's is that task done.
        run: spec -> result (a JSON-able dict); a module-level function (shipped to the workers by cloudpickle).
            The log keeps ``{**result, **spec}``.
        log: the run log (:class:`RunLog`).
        workers: worker processes of the LocalCluster (default: :func:`cores`); 0: in this process, without Dask.
        scheduler: the address of an existing Dask scheduler to use instead of a LocalCluster.
        client: an existing ``dask.distributed.Client`` to use (the tests' in-process cluster); not closed here.
        describe: run -> the text of its progress line (default: its spec).
        resume_hint: how to resume, said when the study is interrupted.

    Returns:
        The runs of ``tasks``, in their order.

    Raises:
        StudyError: a task failed (its spec in the message; the tasks not yet finished are cancelled).
        SystemExit(130): interrupted (Ctrl-C), after one line saying how to resume.
    """
    tasks = [json.loads(json.dumps(t)) for t in tasks]  # as they will read back from the log
    todo = [t for t in tasks if log.find(t) is None]
    total, done0 = len(tasks), len(tasks) - len(todo)
    describe = describe or (lambda r: json.dumps({k: r[k] for k in tasks[0]}))
    workers = cores() if workers is None else workers
    if workers < 0:
        raise ValueError(f"workers must be >= 0, got {workers}")
    where = _where(workers, scheduler, client)
    print(f"study: {total} tasks, {done0} already in {log.path}, {len(todo)} to run in {where}", flush=True)
    t0 = time.perf_counter()
    finished = 0

    def record(spec, result, seconds):
        nonlocal finished
        if not isinstance(result, dict):
            raise StudyError(f"task {json.dumps(spec)} returned {type(result).__name__}, not a dict", spec)
        r = {**result, **spec}
        try:
            log.add(r)
        except (TypeError, ValueError) as e:  # not JSON-able; nothing was written
            raise StudyError(f"task {json.dumps(spec)} returned a result the log cannot keep: {e}", spec) from e
        finished += 1
        elapsed = time.perf_counter() - t0
        left = elapsed / finished * (len(todo) - finished)
        print(
            f"[{done0 + finished}/{total}] {describe(r)} ({seconds:.0f} s; {_duration(elapsed)} elapsed, "
            f"about {_duration(left)} left)",
            flush=True,
        )

    def failed(spec, e):
        return StudyError(f"task {json.dumps(spec)} failed: {type(e).__name__}: {e} (finished tasks kept in {log.path})", spec)

    try:
        if todo and workers == 0 and scheduler is None and client is None:
            for spec in todo:
                try:
                    result, seconds = _task(run, spec)
                except Exception as e:
                    raise failed(spec, e) from e
                record(spec, result, seconds)
        elif todo:
            _run_distributed(todo, run, record, failed, workers=workers, scheduler=scheduler, client=client)
    except KeyboardInterrupt:
        kept = f"{done0 + finished} of {total} tasks finished, kept in {log.path}"
        print(f"\ninterrupted: {kept}; {resume_hint} to resume", flush=True)
        raise SystemExit(130) from None
    return [log.find(t) for t in tasks]


def _where(workers, scheduler, client) -> str:
    """Where the tasks run, in words."""
    if workers == 0 and scheduler is None and client is None:
        return "this process"
    if client is not None:
        return "the given client"
    if scheduler is not None:
        return f"the cluster at {scheduler}"
    return f"a LocalCluster of {workers} worker{'s' * (workers != 1)}"


def _run_distributed(todo, run, record, failed, *, workers, scheduler, client):
    import cloudpickle
    from distributed import Client, LocalCluster, as_completed

    # This module's _task reaches the workers by value: an existing cluster's workers need not import it.
    cloudpickle.register_pickle_by_value(sys.modules[__name__])
    cluster = own = None
    if client is None:
        if scheduler is None:
            # The workers ignore Ctrl-C (a disposition their processes inherit): this process alone ends
            # the study, quietly, and closes them; the workers keep no state to save.
            handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
            try:
                env = {k: " ".join(filter(None, (v, os.environ.get(k)))) for k, v in WORKER_ENV.items()}  # the user's win
                # silence_logs: a task's error comes back with its future; the workers' warnings on closing
                # with tasks cancelled (Ctrl-C) are not news
                cluster = LocalCluster(
                    n_workers=workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=":0",
                    env=env,
                    silence_logs=logging.ERROR,
                )
            finally:
                signal.signal(signal.SIGINT, handler)
            client = own = Client(cluster)
        else:
            client = own = Client(scheduler)
    futures = {}
    try:
        for spec in todo:
            futures[client.submit(_task, run, spec, pure=False)] = spec
        for future in as_completed(futures):
            spec = futures.pop(future)
            try:
                result, seconds = future.result()
            except Exception as e:
                raise failed(spec, e) from e
            record(spec, result, seconds)
    finally:
        if futures and cluster is None:  # (a LocalCluster of ours is closed, its tasks with it)
            client.cancel(list(futures))
        if own is not None:
            own.close()
        if cluster is not None:
            cluster.close()
