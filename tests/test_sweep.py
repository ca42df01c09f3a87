"""Sweeps: grids and seeds, the resumable result store, Dask execution, checkpoints."""

import functools
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from gelgrain import Box, Packing, sweep
from gelgrain.io.gsd import write_packing
from gelgrain.sweep import Grid, GridError, ResultStore, StoreError

ROOT = Path(__file__).resolve().parents[1]

PARAMS = {"alpha": sweep.real(0.0, 1.0), "config": sweep.integer(0),
          "rc": sweep.Parameter("rc", sweep.real(1.0), default=1.05, doc="well range [-]")}


def make_grid(seed=11, **kw):
    return Grid({"alpha": [0.0, 0.5, 1.0], "config": [0, 1, 2]}, parameters=PARAMS, seed=seed,
                **kw)


def _tally(d, prefix):
    out = {}
    for p in Path(d).glob(f"{prefix}~*"):
        key = p.name.split("~")[1]
        out[key] = out.get(key, 0) + 1
    return out


def marked_task(alpha, config, rc, seed, *, marker_dir, block_at=None, kill_once=None,
                fail_at=None):
    """A pure task that leaves marker files: start~<task>~<uuid> and done~<task>~<uuid>."""
    d = Path(marker_dir)
    name = f"{alpha}-{config}"
    (d / f"start~{name}~{uuid.uuid4().hex}").touch()
    if block_at is not None and [alpha, config] == list(block_at):
        while not (d / "release").exists():  # the parent SIGKILLs us here
            time.sleep(0.05)
    if kill_once is not None and [alpha, config] == list(kill_once):
        flag = d / "killed"
        if not flag.exists():
            flag.touch()
            os.kill(os.getpid(), signal.SIGKILL)  # takes the whole worker process down
    if fail_at is not None and [alpha, config] == list(fail_at):
        raise RuntimeError(f"boom at alpha={alpha}")
    rng = np.random.default_rng(seed)
    rows = [{"x": float(rng.random()), "y": rng.normal(), "i": np.int64(i), "rc2": rc * 2}
            for i in range(2)]
    (d / f"done~{name}~{uuid.uuid4().hex}").touch()
    return rows


def _fn(marker_dir, **kw):
    Path(marker_dir).mkdir(parents=True, exist_ok=True)
    return functools.partial(marked_task, marker_dir=str(marker_dir), **kw)


def _reference_table(tmp_path):
    res = sweep.run(_fn(tmp_path / "ref_markers"), make_grid(), store=tmp_path / "ref",
                    client=False, progress=False)
    assert res.ok and res.n_computed == 9
    return (tmp_path / "ref" / "results.csv").read_bytes()


def _leftovers(store):
    return [p for p in Path(store).rglob(".*") if p.name != ".lock"]


# ------------------------------------------------------------------------------ grids, seeds
def test_grid_product_order_defaults_and_ids():
    g = make_grid()
    assert len(g) == 9 and g.names == ("alpha", "config", "rc")
    assert [t.params["config"] for t in g][:4] == [0, 1, 2, 0]  # last name fastest
    assert all(t.params["rc"] == 1.05 for t in g)  # default filled in
    assert len(set(g.ids)) == 9 and all(len(i) == 16 for i in g.ids)
    assert isinstance(g[0].params["alpha"], float) and isinstance(g[0].params["config"], int)
    # an explicit list of dicts with the same tasks gives the same ids and seeds
    explicit = Grid([dict(t.params) for t in reversed(g.tasks)], parameters=PARAMS, seed=11)
    by_id = {t.id: t.seed for t in explicit}
    assert by_id == {t.id: t.seed for t in g}


def test_seeds_pinned_and_independent_of_grid():
    g = make_grid()
    t = g[4]
    # pinned: changing the derivation would silently invalidate every existing store
    ss = np.random.SeedSequence(entropy=11, spawn_key=tuple(
        int(w) for w in np.frombuffer(
            __import__("hashlib").sha256(sweep.grid.canonical_json(t.params).encode())
            .digest()[:16], "<u4")))
    assert t.seed == int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
    assert t.seed_sequence.spawn_key == ss.spawn_key
    assert sweep.task_id({"alpha": 0.5, "config": 1, "rc": 1.05}) == t.id
    assert 0 <= t.seed < 2**63
    # a subset grid (e.g. a second worker's share) gives the same seeds
    sub = Grid([dict(t.params)], parameters=PARAMS, seed=11)
    assert sub[0].seed == t.seed and sub[0].id == t.id
    # another sweep seed changes every seed; seeds are distinct across tasks
    other = make_grid(seed=12)
    assert all(a.seed != b.seed for a, b in zip(g, other, strict=True))
    assert len({x.seed for x in g}) == 9
    # seed_keys: every alpha of one configuration shares its seed (same packing)
    shared = make_grid(seed_keys=("config",))
    seeds = {}
    for x in shared:
        seeds.setdefault(x.params["config"], set()).add(x.seed)
    assert all(len(s) == 1 for s in seeds.values()) and len(seeds) == 3
    # the task's rng is reproducible
    assert t.rng().random() == np.random.default_rng(t.seed_sequence).random()


@pytest.mark.parametrize("spec, match", [
    ({}, "no parameters"),
    ({"alpha": [], "config": [0]}, "empty list of values"),
    ([], "empty list of tasks"),
    ({"alpha": [0.5, 1.5], "config": [0]}, r"alpha: got 1.5; expected a value in \[0.0, 1.0\]"),
    ({"alpha": [-0.1], "config": [0]}, "alpha: got -0.1"),
    ({"alpha": [0.5], "config": [0], "phi": [0.6]}, r"unknown parameter\(s\) \['phi'\]"),
    ({"alpha": [0.5]}, "required parameter 'config' missing"),
    ({"alpha": 0.5, "config": [0]}, "expected a list of values"),
    ({"alpha": [0.5], "config": [1.5]}, "config"),
    ([{"alpha": 0.5, "config": 0}, {"alpha": 0.5, "config": 0}], "duplicates task 0"),
    ({"alpha": [0.5], "config": [0], "rc": [0.9]}, "rc: got 0.9"),
    ("alpha=0.5", "expected a dict"),
])
def test_bad_grids_rejected_before_running(tmp_path, spec, match):
    calls = []
    with pytest.raises(GridError, match=match):
        Grid(spec, parameters=PARAMS)
    with pytest.raises(GridError):
        sweep.run(lambda **kw: calls.append(kw), Grid(spec, parameters=PARAMS),
                  store=tmp_path / "s", client=False, progress=False)
    assert calls == [] and not (tmp_path / "s").exists()


def test_bad_grid_values_without_declared_parameters():
    with pytest.raises(GridError, match="finite"):
        Grid({"a": [float("nan")]})
    with pytest.raises(GridError, match="JSON data"):
        Grid({"a": [object()]})
    with pytest.raises(GridError, match="same names"):
        Grid([{"a": 1}, {"b": 2}])
    with pytest.raises(GridError, match="seed"):
        Grid({"a": [1]}, seed=-1)
    with pytest.raises(GridError, match="seed_keys"):
        Grid({"a": [1]}, seed_keys=("b",))
    with pytest.raises(GridError, match="one of"):
        Grid({"m": ["x"]}, parameters={"m": sweep.choice("paper", "bisection")})


# ------------------------------------------------------------------------------ store, resume
def test_serial_run_store_contents_and_resume(tmp_path):
    marks = tmp_path / "m"
    res = sweep.run(_fn(marks), make_grid(), store=tmp_path / "s", client=False, progress=False)
    assert res.ok and (res.n_skipped, res.n_computed) == (0, 9) and res.mode == "serial"
    rec = json.loads((tmp_path / "s" / "tasks" / f"{make_grid()[0].id}.json").read_text())
    for key in ("params", "seed", "gelgrain_version", "wall_time_s", "rows", "checksum",
                "function", "started_utc", "host"):
        assert key in rec
    assert rec["function"] == "tests.test_sweep:marked_task"
    rows = sweep.read_table(res.table["csv"])
    assert len(rows) == 18 and list(rows[0]) == ["task_id", "alpha", "config", "rc", "seed",
                                                 "x", "y", "i", "rc2"]
    # CSV floats round-trip exactly; the rows carry the task's seed
    assert [float(r["x"]) for r in rows] == [r["x"] for r in res.rows]
    t0 = make_grid()[0]
    assert rows[0]["seed"] == str(t0.seed)
    assert float(rows[0]["x"]) == np.random.default_rng(t0.seed).random()
    # re-running computes nothing and rebuilds the same table
    before = Path(res.table["csv"]).read_bytes()
    again = sweep.run(_fn(marks), make_grid(), store=tmp_path / "s", client=False,
                      progress=False)
    assert (again.n_skipped, again.n_computed) == (9, 0)
    assert Path(again.table["csv"]).read_bytes() == before
    assert set(_tally(marks, "done").values()) == {1}
    # resume=False on a store with finished tasks is refused; force recomputes all
    with pytest.raises(StoreError, match="resume=True"):
        sweep.run(_fn(marks), make_grid(), store=tmp_path / "s", client=False, progress=False,
                  resume=False)
    forced = sweep.run(_fn(marks), make_grid(), store=tmp_path / "s", client=False,
                       progress=False, force=True)
    assert forced.n_computed == 9 and set(_tally(marks, "done").values()) == {2}
    assert Path(forced.table["csv"]).read_bytes() == before
    # a store made with another sweep seed is not mixed in
    with pytest.raises(StoreError, match="seed 11"):
        sweep.run(_fn(marks), make_grid(seed=5), store=tmp_path / "s", client=False,
                  progress=False)


def test_parquet_table_equals_csv(tmp_path):
    """With pyarrow installed (the test extra), the consolidated table is also written as
    Parquet, with the CSV's columns and exactly its values, typed."""
    pq = pytest.importorskip("pyarrow.parquet")
    res = sweep.run(_fn(tmp_path / "m"), make_grid(), store=tmp_path / "s", client=False,
                    progress=False)
    assert "parquet" in res.table, res.table.get("parquet_error")
    t = pq.read_table(res.table["parquet"])
    rows = sweep.read_table(res.table["csv"])
    assert t.column_names == list(rows[0])
    got = t.to_pylist()
    assert len(got) == len(rows) == 18
    for a, b in zip(got, rows, strict=True):
        assert a["task_id"] == b["task_id"] and a["seed"] == int(b["seed"])
        assert a["x"] == float(b["x"]) and a["y"] == float(b["y"]) and a["i"] == int(b["i"])
        assert a["alpha"] == float(b["alpha"]) and a["config"] == int(b["config"])
    assert not _leftovers(tmp_path / "s")


def test_sigkill_then_resume_identical_table(tmp_path):
    """A sweep SIGKILLed part way, resumed, gives the uninterrupted table; no finished task is
    computed twice and no partial file is left behind."""
    reference = _reference_table(tmp_path)
    marks, store = tmp_path / "marks", tmp_path / "store"
    marks.mkdir()
    script = (
        "import sys, functools\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        "from tests.test_sweep import marked_task, make_grid\n"
        "from gelgrain import sweep\n"
        f"fn = functools.partial(marked_task, marker_dir={str(marks)!r}, block_at=(0.5, 1))\n"
        f"sweep.run(fn, make_grid(), store={str(store)!r}, client=False, progress=False)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT)
    try:
        deadline = time.time() + 90
        while not _tally(marks, "start").get("0.5-1"):
            assert proc.poll() is None, proc.stdout.read().decode()
            assert time.time() < deadline, "the sweep subprocess did not reach task 4"
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    finished = sorted(p.stem for p in (store / "tasks").glob("*.json"))
    assert len(finished) == 4  # grid order: tasks 0..3 done, task 4 was running
    res = sweep.run(_fn(marks), make_grid(), store=store, client=False, progress=False)
    assert res.ok and (res.n_skipped, res.n_computed) == (4, 5)
    assert (store / "results.csv").read_bytes() == reference
    done, started = _tally(marks, "done"), _tally(marks, "start")
    assert len(done) == 9 and set(done.values()) == {1}  # no finished task computed twice
    assert started["0.5-1"] == 2  # only the killed one ran again
    assert _leftovers(store) == [] and list((store / "corrupt").iterdir()) == []


def test_corrupt_truncated_and_foreign_files_recomputed(tmp_path):
    marks, store = tmp_path / "m", tmp_path / "s"
    grid = make_grid()
    first = sweep.run(_fn(marks), grid, store=store, client=False, progress=False)
    table = Path(first.table["csv"]).read_bytes()
    a, b, c, d = (store / "tasks" / f"{grid[i].id}.json" for i in (1, 4, 6, 7))
    a.write_text(a.read_text()[: len(a.read_text()) // 2])  # truncated
    rec = json.loads(b.read_text())
    rec["rows"][0]["x"] = 0.123  # valid JSON, wrong data: checksum mismatch
    b.write_text(json.dumps(rec))
    c.write_text(d.read_text())  # another task's (valid) record under this id
    stale = store / "tasks" / f".{grid[2].id}.json.abc123.json"
    stale.write_text('{"partial')  # left by a writer killed mid-write
    res = sweep.run(_fn(marks), grid, store=store, client=False, progress=False)
    assert res.ok and res.n_computed == 3 and res.n_skipped == 6
    reasons = {i["task_id"]: i["reason"] for i in res.invalid}
    assert set(reasons) == {grid[1].id, grid[4].id, grid[6].id}
    assert "unreadable JSON" in reasons[grid[1].id]
    assert "checksum" in reasons[grid[4].id]
    assert "holds task" in reasons[grid[6].id]
    assert Path(res.table["csv"]).read_bytes() == table  # never read as data
    assert len(list((store / "corrupt").iterdir())) == 3
    assert not stale.exists() and _leftovers(store) == []
    done = _tally(marks, "done")
    assert {k for k, v in done.items() if v == 2} == {"0.0-1", "0.5-1", "1.0-0"}


def test_failures_retried_reported_and_rest_finished(tmp_path):
    marks, store = tmp_path / "m", tmp_path / "s"
    res = sweep.run(_fn(marks, fail_at=(1.0, 2)), make_grid(), store=store, client=False,
                    progress=False, retries=1)
    assert not res.ok and res.n_computed == 8 and len(res.failures) == 1
    f = res.failures[0]
    assert f.params == {"alpha": 1.0, "config": 2, "rc": 1.05} and f.attempts == 2
    assert "RuntimeError: boom at alpha=1.0" in f.error
    assert "marked_task" in f.traceback and "Traceback" in f.traceback
    assert _tally(marks, "start")["1.0-2"] == 2  # 1 + retries attempts
    assert "FAILED task" in str(res) and "boom" in str(res)
    summary = json.loads((store / "summary.json").read_text())
    assert summary["n_failed"] == 1 and summary["failures"][0]["params"]["config"] == 2
    assert (store / "failed" / f"{f.task_id}.json").exists()
    assert len(res.rows) == 16  # the failed task has no rows
    fixed = sweep.run(_fn(marks), make_grid(), store=store, client=False, progress=False)
    assert fixed.ok and fixed.n_computed == 1
    assert not (store / "failed" / f"{f.task_id}.json").exists()


def test_bad_results_are_task_failures(tmp_path):
    def bad(a, seed):
        return {"obj": object()} if a == 1 else ({"a": 99} if a == 2 else 5)

    res = sweep.run(bad, Grid({"a": [1, 2, 3]}), store=tmp_path / "s", client=False,
                    progress=False, retries=0)
    errs = {f.params["a"]: f.error for f in res.failures}
    assert len(errs) == 3
    assert "TypeError: row 0, column 'obj'" in errs[1]
    assert "differs from the task's a = 2" in errs[2]
    assert "returned int" in errs[3]


def test_store_lock_and_call_task(tmp_path):
    with ResultStore(tmp_path / "s"), pytest.raises(StoreError, match="in use"):
        ResultStore(tmp_path / "s")
    res = sweep.run(lambda task: {"sq": task.params["a"] ** 2, "tid": task.id},
                    Grid({"a": [1, 2]}), store=tmp_path / "s", client=False, progress=False,
                    call="task")
    assert [r["sq"] for r in res.rows] == [1, 4] and res.rows[0]["tid"] == res.rows[0]["task_id"]


def test_plan_local_cluster():
    assert sweep.plan_local_cluster(100, n_cores=8) == (8, 1, 1)
    assert sweep.plan_local_cluster(2, n_cores=8) == (2, 1, 4)  # few tasks: numba threads
    assert sweep.plan_local_cluster(100, threads_per_worker=2, n_cores=8) == (4, 2, 1)
    assert sweep.plan_local_cluster(3, n_workers=1, n_cores=2) == (1, 1, 2)
    with pytest.raises(ValueError, match="n_workers"):
        sweep.plan_local_cluster(3, n_workers=0)


# ------------------------------------------------------------------------------ dask
@pytest.mark.timeout(240)
def test_dask_local_cluster_matches_serial_and_survives_killed_worker(tmp_path):
    reference = _reference_table(tmp_path)
    marks = tmp_path / "dm"
    res = sweep.run(_fn(marks, kill_once=(0.5, 1)), make_grid(), store=tmp_path / "d",
                    n_workers=2, progress=False)
    assert res.mode.startswith("LocalCluster(2 workers")
    assert (marks / "killed").exists()  # a worker process really died mid-task
    assert res.ok, str(res)
    assert (tmp_path / "d" / "results.csv").read_bytes() == reference
    assert _tally(marks, "start")["0.5-1"] == 2 and set(_tally(marks, "done").values()) == {1}


@pytest.mark.timeout(120)
def test_dask_one_worker_client_same_table(tmp_path):
    from distributed import Client

    reference = _reference_table(tmp_path)
    with Client(processes=False, n_workers=1, threads_per_worker=1,
                dashboard_address=None) as client:
        res = sweep.run(_fn(tmp_path / "cm", fail_at=(0.0, 0)), make_grid(),
                        store=tmp_path / "c", client=client, progress=False, retries=1)
        assert len(res.failures) == 1 and "boom" in res.failures[0].traceback
        res = sweep.run(_fn(tmp_path / "cm"), make_grid(), store=tmp_path / "c", client=client,
                        progress=False)
    assert res.ok and res.n_computed == 1
    assert (tmp_path / "c" / "results.csv").read_bytes() == reference
    with pytest.raises(ValueError, match="scheduler"):
        sweep.run(_fn(tmp_path / "x"), make_grid(), store=tmp_path / "x",
                  scheduler="no-such-file.json", progress=False)


def _slow_task(a, seed, *, fail=False):
    time.sleep(0.3)
    if fail:
        raise RuntimeError("slow boom")
    return {"sq": a * a}


@pytest.mark.timeout(120)
def test_dask_loop_waits_on_futures_not_yet_finished(tmp_path, monkeypatch):
    """as_completed can yield a future whose result was lost since (its worker died before the
    client fetched it; Dask recomputes it): the loop must wait for it, not report a failure."""
    import distributed
    from distributed import Client

    monkeypatch.setattr(distributed, "as_completed", lambda futs: iter(list(futs)))
    with Client(processes=False, n_workers=1, threads_per_worker=1,
                dashboard_address=None) as client:
        res = sweep.run(_slow_task, Grid({"a": [1, 2, 3]}), store=tmp_path / "s",
                        client=client, progress=False)
        assert res.ok, str(res)
        assert [r["sq"] for r in res.rows] == [1, 4, 9]
        res = sweep.run(functools.partial(_slow_task, fail=True), Grid({"a": [4]}),
                        store=tmp_path / "f", client=client, progress=False, retries=0)
    assert len(res.failures) == 1 and "slow boom" in res.failures[0].traceback


# ------------------------------------------------------------------------------ checkpoints
def _simulate(ckpt, n_steps, crash_at=None):
    """A toy long run: random kicks of a packing with a Generator and a velocity array."""
    start = ckpt.load()
    if start is None:
        rng = np.random.default_rng(5)
        p = Packing(Box(4.0, 5.0, 6.0, 0.1), rng.random((20, 3)) * 3, np.full(20, 0.9),
                    np.arange(20) % 2, metadata={"protocol": "toy", "nested": {"a": [1, 2]}})
        state, step = {"v": np.zeros((20, 3)), "energy": 0.0}, 0
    else:
        p, state, step = start.packing, start.state, start.step
        rng = np.random.default_rng()
        rng.bit_generator.state = state["rng"]
    x = p.unwrapped_positions
    first = step
    while step < n_steps:
        if step == crash_at:
            raise KeyboardInterrupt
        kick = rng.normal(size=(20, 3)) * 0.01
        state["v"] = 0.9 * state["v"] + kick
        x = x + state["v"]
        state["energy"] = float(np.sum(state["v"] ** 2))
        step += 1
        state["rng"] = rng.bit_generator.state
        if step % ckpt.every == 0:  # build the Packing only when it is saved
            p = p.replace(positions=x, images=np.zeros((20, 3), np.int64))
            assert ckpt.maybe_save(step, p, state)
            x = p.unwrapped_positions
    return p.replace(positions=x, images=np.zeros((20, 3), np.int64)), state, step - first


def test_checkpoint_resume_is_exact(tmp_path):
    full, full_state, n_full = _simulate(sweep.Checkpoint(tmp_path / "a.gsd", every=10), 50)
    ck = sweep.Checkpoint(tmp_path / "b.gsd", every=10)
    with pytest.raises(KeyboardInterrupt):
        _simulate(ck, 50, crash_at=37)
    restart = sweep.Checkpoint(tmp_path / "b.gsd", every=10).load()
    assert restart.step == 30 and restart.packing.metadata["nested"] == {"a": [1, 2]}
    assert restart.state["v"].dtype == np.float64 and restart.state["v"].shape == (20, 3)
    resumed, state, n_resumed = _simulate(sweep.Checkpoint(tmp_path / "b.gsd", every=10), 50)
    assert (n_full, n_resumed) == (50, 20)  # restarted at step 30, not from zero
    np.testing.assert_array_equal(resumed.positions, full.positions)
    np.testing.assert_array_equal(resumed.images, full.images)
    np.testing.assert_array_equal(state["v"], full_state["v"])
    assert resumed.box == full.box and resumed.types == full.types
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_checkpoint_errors(tmp_path):
    ck = sweep.Checkpoint(tmp_path / "c.gsd", every=3)
    assert ck.load() is None
    p = Packing(Box.cube(3.0), np.zeros((2, 3)), np.ones(2))
    assert not ck.maybe_save(2, p, {}) and ck.maybe_save(3, p, {})
    with pytest.raises(ValueError, match="ndim 3"):
        ck.save(4, p, {"bad": np.zeros((2, 2, 2))})
    with pytest.raises(TypeError, match="JSON"):
        ck.save(4, p, {"bad": object()})
    with pytest.raises(ValueError, match="every"):
        sweep.Checkpoint(tmp_path / "x.gsd", every=0)
    write_packing(tmp_path / "plain.gsd", p)
    with pytest.raises(ValueError, match="without checkpoint state"):
        sweep.Checkpoint(tmp_path / "plain.gsd").load()
    (tmp_path / "junk.gsd").write_text("not gsd")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        sweep.Checkpoint(tmp_path / "junk.gsd").load()


# ------------------------------------------------------------------------------ CLI
def cli_task(alpha, config, rc, seed):
    return {"u": float(np.random.default_rng(seed).random()) * alpha}


cli_task.sweep_parameters = PARAMS


def test_cli_sweep(tmp_path):
    from gelgrain.cli import main

    (tmp_path / "grid.json").write_text(json.dumps({"alpha": [0.0, 1.0], "config": [0, 1]}))
    args = ["sweep", "tests.test_sweep:cli_task", str(tmp_path / "grid.json"),
            str(tmp_path / "s"), "--seed", "11", "--serial", "--quiet"]
    assert main(args) == 0
    rows = sweep.read_table(tmp_path / "s" / "results.csv")
    grid = Grid({"alpha": [0.0, 1.0], "config": [0, 1]}, parameters=PARAMS, seed=11)
    assert [float(r["u"]) for r in rows] == [
        cli_task(**t.params, seed=t.seed)["u"] for t in grid]
    (tmp_path / "bad.json").write_text(json.dumps({"alpha": [2.0], "config": [0]}))
    assert main(["sweep", "tests.test_sweep:cli_task", str(tmp_path / "bad.json"),
                 str(tmp_path / "b"), "--serial", "--quiet"]) == 1  # validated by the study
    assert not (tmp_path / "b").exists()
