"""The study runner of the sweeps (sweeps/runlog.py) with cheap tasks, no fit: results complete on a Dask
cluster (in-process, by scheduler address, and worker processes in float64), the log resumes, a failing
task names its spec, Ctrl-C ends quietly with the finished tasks kept, and the serial mode agrees."""

import json
import os
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sweeps"))

from distributed import Client, LocalCluster  # noqa: E402
from runlog import RunLog, StudyError, run_study  # noqa: E402

TASKS = [{"x": x, "tag": [x, "a"]} for x in range(6)]


def square(task):
    return {"y": task["x"] ** 2, "x": -1}  # the spec's fields win over the result's


def fail_at_3(task):
    if task["x"] == 3:
        raise ValueError("no fit at x = 3")
    return square(task)


def must_not_run(task):
    raise AssertionError(f"ran {task} again")


def interrupt_at_2(task):
    if task["x"] == 2:
        raise KeyboardInterrupt
    return square(task)


def precision(task):
    import jax.numpy as jnp

    return {"dtype": str(jnp.ones(1).dtype), "xla_flags": os.environ.get("XLA_FLAGS", "")}


@pytest.fixture(scope="module")
def cluster():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0") as c:
        yield c


def test_results_complete_resume_and_serial_agrees(tmp_path, cluster, capsys):
    with Client(cluster) as client:
        runs = run_study(TASKS, square, RunLog(tmp_path / "dask"), client=client)
    assert [(r["x"], r["tag"], r["y"]) for r in runs] == [(t["x"], t["tag"], t["x"] ** 2) for t in TASKS]
    lines = (tmp_path / "dask" / "runs.jsonl").read_text().splitlines()
    assert sorted(json.loads(x)["x"] for x in lines) == list(range(6))
    out = capsys.readouterr().out
    assert "6 to run" in out and "[6/6]" in out and "left)" in out
    # resumed: nothing runs again, the same runs come back (a new RunLog reads them from the file)
    assert run_study(TASKS, must_not_run, RunLog(tmp_path / "dask"), scheduler=cluster.scheduler_address) == runs
    assert "6 already in" in capsys.readouterr().out
    # by scheduler address, half done before: only the other half runs
    log = RunLog(tmp_path / "half")
    for r in runs[:3]:
        log.add(r)
    assert run_study(TASKS, square, log, scheduler=cluster.scheduler_address) == runs
    assert len((tmp_path / "half" / "runs.jsonl").read_text().splitlines()) == 6
    # in this process, without Dask: the same runs, in task order
    assert run_study(TASKS, square, RunLog(tmp_path / "serial"), workers=0) == runs
    assert [json.loads(x)["x"] for x in (tmp_path / "serial" / "runs.jsonl").read_text().splitlines()] == list(range(6))


@pytest.mark.parametrize("mode", ["dask", "serial"])
def test_a_failing_task_names_its_spec(tmp_path, cluster, mode):
    log = RunLog(tmp_path)
    where = {"scheduler": cluster.scheduler_address} if mode == "dask" else {"workers": 0}
    with pytest.raises(StudyError, match=r'task \{"x": 3, "tag": \[3, "a"\]\} failed: ValueError: no fit at x = 3') as e:
        run_study(TASKS, fail_at_3, log, **where)
    assert e.value.spec == TASKS[3]
    kept = [json.loads(x)["x"] for x in (tmp_path / "runs.jsonl").read_text().splitlines()]
    assert 3 not in kept and (mode == "dask" or kept == [0, 1, 2])
    assert len(run_study(TASKS, square, RunLog(tmp_path), **where)) == 6  # the rest, on resume


def test_interrupted_ends_quietly_and_resumes(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run_study(TASKS, interrupt_at_2, RunLog(tmp_path), workers=0, resume_hint="run it again")
    assert e.value.code == 130
    assert capsys.readouterr().out.splitlines()[-1] == (
        f"interrupted: 2 of 6 tasks finished, kept in {tmp_path / 'runs.jsonl'}; run it again to resume"
    )
    assert len(run_study(TASKS, square, RunLog(tmp_path), workers=0)) == 6


def test_results_the_log_cannot_keep(tmp_path):
    with pytest.raises(StudyError, match="returned list, not a dict"):
        run_study(TASKS, lambda t: [t["x"]], RunLog(tmp_path), workers=0)
    with pytest.raises(StudyError, match="cannot keep"):
        run_study(TASKS, lambda t: {"y": object()}, RunLog(tmp_path), workers=0)
    assert not (tmp_path / "runs.jsonl").exists() or not (tmp_path / "runs.jsonl").read_text()


def test_worker_processes_run_in_float64_on_one_xla_thread(tmp_path):
    (run,) = run_study([{"x": 0}], precision, RunLog(tmp_path), workers=1)
    assert run["dtype"] == "float64"
    assert "--xla_cpu_multi_thread_eigen=false" in run["xla_flags"]


def test_the_outside_effect_sweep_hides_one_component_on_one_side_and_judges_component_and_side():
    """sweeps/discovery_outside.py: the hidden shape touches only its component where its angle is positive;
    a run passes only with nothing named, that component alone unexplained and no bin of its angle on the
    other side (rows of other bins do not count against it)."""
    import numpy as np
    from discovery_outside import hide, judge

    import rudderjax as rj

    n = 5
    camp = rj.Campaign(
        test_id=np.array([f"t{i}" for i in range(n)]),
        test_type=np.full(n, ""),
        ukc=np.ones(n),
        u=np.ones(n),
        v=np.array([-0.1, 0.1, 0, 0, 0]),
        r=np.zeros(n),
        n=np.full(n, 5.0),
        delta=np.array([-10.0, 0.0, 10.0, 20.0, -20.0]),
        F_X=np.full(n, 2.0),
        F_Y=np.full(n, 4.0),
        F_Q=np.full(n, 1.0),
        T_P=None,
    )
    y = hide(camp, "F_Y, delta > 0")
    np.testing.assert_array_equal(y.F_Y, [4.0, 4.0, 4.6, 4.6, 4.0])
    assert np.array_equal(y.F_X, camp.F_X) and np.array_equal(y.F_Q, camp.F_Q)
    x = hide(camp, "F_X, beta > 0")  # beta = atan2(-v, u): positive where v < 0
    np.testing.assert_allclose(x.F_X, [2.3, 2.0, 2.0, 2.0, 2.0])
    right = ["F_Y, delta in [10, 20) deg", "F_Y, yaw tests", "F_Y, beta in [-30, 0) deg"]
    assert judge("F_Y, delta > 0", [], right)["passed"]
    assert not judge("F_Y, delta > 0", ["separate_xy"], right)["passed"]
    assert not judge("F_Y, delta > 0", [], [*right, "F_X, quadrant 1"])["passed"]
    assert not judge("F_Y, delta > 0", [], [*right, "F_Y, delta in [-20, -10) deg"])["passed"]
    assert not judge("F_X, beta > 0", [], ["F_X, beta in [-30, 0) deg"])["passed"]
    assert not judge("F_Y, delta > 0", [], [])["passed"]
