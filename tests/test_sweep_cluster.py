"""`iwp sweep` on a real Dask cluster: a `dask scheduler` and `dask worker` processes on
127.0.0.1, started here and stopped by PID. Two sweeps of the same sweep file over different
base configs on one scheduler each get their own rows (the task keys name the content); a
worker killed with SIGKILL mid-sweep costs only the chunks it had in flight, and the result is
complete and equal to a local run. The workers preload tests/sweep_gate.py, which holds chunks
at a gate the test opens and logs every execution: the test waits on those events and on the
scheduler's task states, never on a sleep."""
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from simulation import binding, sweep, sweep_spec, sweep_table

distributed = pytest.importorskip("distributed")
DEADLINE = 120.0  # s: an event that has not happened by then is a failure, not a wait


@pytest.fixture(scope="module")
def lib(c_build):
    return binding.load("f64")


def _wait(what, condition):
    end = time.monotonic() + DEADLINE
    while not condition():
        if time.monotonic() > end:
            raise AssertionError(f"waited {DEADLINE:g} s for {what}")
        time.sleep(0.02)


class Cluster:
    """A scheduler and named workers (one thread each, no nanny: a killed worker stays dead)."""

    def __init__(self, repo, folder, names):
        self.folder, self.gate = folder, folder / "gate"
        self.gate.mkdir()
        dask = Path(sys.executable).with_name("dask")
        env = {**os.environ, "IWP_TEST_GATE": str(self.gate), "PYTHONPATH": str(repo)}
        self.repo, self.env, self.dask = repo, env, dask
        file = folder / "scheduler.json"
        self.procs = {"scheduler": subprocess.Popen(
            [dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", file],
            cwd=repo, env=env, stdout=subprocess.DEVNULL, stderr=open(folder / "scheduler.log", "w"))}
        _wait("the scheduler file", lambda: file.exists() and file.stat().st_size > 0)
        self.address = json.loads(file.read_text())["address"]
        for name in names:
            self.start_worker(name)
        self.client = distributed.Client(self.address, timeout=DEADLINE)
        self.client.wait_for_workers(len(names), timeout=DEADLINE)

    def start_worker(self, name):
        self.procs[name] = subprocess.Popen(
            [self.dask, "worker", self.address, "--name", name, "--nthreads", "1", "--no-nanny", "--no-dashboard",
             "--preload", self.repo / "tests" / "sweep_gate.py"],
            cwd=self.repo, env=self.env, stdout=subprocess.DEVNULL, stderr=open(self.folder / f"{name}.log", "w"))

    def alive(self, name):
        return name in self.procs and self.procs[name].poll() is None

    def worker_address(self, name):
        return next(a for a, w in self.client.scheduler_info()["workers"].items() if w["name"] == name)

    def stop(self):
        self.client.close()
        for proc in reversed(list(self.procs.values())):
            if proc.poll() is None:
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture(scope="module")
def shared_cluster(repo, tmp_path_factory):
    """One scheduler and the workers "keep" and "victim" for this module's tests (starting the
    processes was most of their time); each test resets the gate (reset_gate)."""
    cluster = Cluster(repo, tmp_path_factory.mktemp("cluster"), ("keep", "victim"))
    yield cluster
    cluster.stop()


def reset_gate(cluster):
    for name in ("open", "hold_from", "attempts.log"):
        (cluster.gate / name).unlink(missing_ok=True)
    return cluster


def _study(folder, repo, body, base_text=None):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(base_text or (repo / "configs/paper.toml").read_text())
    (folder / "s.toml").write_text('[sweep]\nbase = "base.toml"\n' + body)
    return sweep_spec.load_sweep(folder / "s.toml")


BODY = """controllers = ["pid", "rac"]
runs = {runs}
chunk = {chunk}
seed = 5
[inputs.plant]
theta = {{ uniform = [-0.2, 0.2], relative = true }}
[inputs.encoder]
pendulum_phase = {{ uniform = [0.0, 1.0] }}
"""


class _Background(threading.Thread):
    def __init__(self, function):
        super().__init__(daemon=True)
        self.function, self.error, self.result = function, None, None
        self.start()

    def run(self):
        try:
            self.result = self.function()
        except BaseException as error:  # re-raised by the test
            self.error = error

    def value(self):
        self.join(DEADLINE)
        assert not self.is_alive(), "the sweep did not finish"
        if self.error is not None:
            raise self.error
        return self.result


def _rows(study, path):
    return sweep_table.read_table(path, sweep_table.schema(study))


def _same(a, b):
    assert list(a) == list(b)
    for k in a:
        assert np.array_equal(a[k], b[k]), k


def test_two_sweeps_of_one_file_on_different_bases_get_their_own_rows(shared_cluster, repo, tmp_path, lib):
    """The same sweep file (so the same file hash) over two base configs that differ in kp, run at
    the same time on one scheduler: keys naming only the file would hand B A's rows."""
    cluster = reset_gate(shared_cluster)
    paper = (repo / "configs/paper.toml").read_text()
    a = _study(tmp_path / "a", repo, BODY.format(runs=4, chunk=2))
    b = _study(tmp_path / "b", repo, BODY.format(runs=4, chunk=2), paper.replace("kp = 10.0", "kp = 14.0", 1))
    assert a.content_hash == b.content_hash and a.base.gains.kp != b.base.gains.kp
    (cluster.gate / "hold_from").write_text("0")  # every chunk waits until both sweeps submitted theirs

    def wanting():
        return cluster.client.run_on_scheduler(
            lambda dask_scheduler: sum(1 for c in dask_scheduler.clients.values() if c.wants_what))

    runs = [_Background(lambda s=s, n=n: sweep.run_sweep(s, tmp_path / n / "out", scheduler=cluster.address,
                                                         progress=False, lib=lib))
            for s, n in ((a, "a"), (b, "b"))]
    _wait("both sweeps' tasks on the scheduler", lambda: wanting() >= 2)
    (cluster.gate / "open").touch()
    remote = [r.value() for r in runs]
    for study, path, name in ((a, remote[0], "a"), (b, remote[1], "b")):
        local = sweep.run_sweep(study, tmp_path / name / "local", progress=False, lib=lib)
        _same(_rows(study, path), _rows(study, local))
    assert not np.array_equal(_rows(a, remote[0])["e1_rms"], _rows(b, remote[1])["e1_rms"])


def test_a_kit_s_library_is_the_one_the_workers_load(shared_cluster, repo, tmp_path, lib):
    """`iwp sweep --kit DIR --scheduler ...`: each task names the client's kit, and the worker maps
    that kit's libiwp_f64.so (not this checkout's build/, which the workers also see)."""
    cluster = reset_gate(shared_cluster)
    kit = tmp_path / "kit"
    shutil.copytree(repo / "generated", kit)
    (kit / "build").mkdir(exist_ok=True)
    shutil.copy2(repo / "build" / "libiwp_f64.so", kit / "build" / "libiwp_f64.so")
    kit_lib = binding.load("f64", kit=kit)
    assert sweep.library_location(kit_lib) is not None and sweep.library_location(lib) is None
    study = _study(tmp_path / "s", repo, BODY.format(runs=4, chunk=1))
    out = sweep.run_sweep(study, tmp_path / "out", scheduler=cluster.address, progress=False, lib=kit_lib)
    names = set(json.loads((tmp_path / "out" / "sweep.json").read_text())["workers"])

    def mapped():
        return Path("/proc/self/maps").read_text()

    maps = {cluster.client.scheduler_info()["workers"][a]["name"]: text
            for a, text in cluster.client.run(mapped).items()}
    assert names and all(str((kit / "build" / "libiwp_f64.so").resolve()) in maps[n] for n in names), names
    _same(_rows(study, out), _rows(study, sweep.run_sweep(study, tmp_path / "local", progress=False, lib=lib)))


def test_a_killed_worker_costs_only_its_chunks_in_flight(shared_cluster, repo, tmp_path, lib):
    cluster = reset_gate(shared_cluster)
    if not cluster.alive("victim"):  # run after a test that killed it: a fresh one
        cluster.start_worker("victim")
        _wait("the victim worker", lambda: any(w["name"] == "victim"
                                               for w in cluster.client.scheduler_info()["workers"].values()))
    study = _study(tmp_path / "s", repo, BODY.format(runs=10, chunk=1))
    hold = 4
    (cluster.gate / "hold_from").write_text(str(hold))  # chunks 0-3 run freely, the rest wait at the gate
    out = tmp_path / "out"
    run = _Background(lambda: sweep.run_sweep(study, out, scheduler=cluster.address, progress=False, lib=lib))
    log = out / sweep.CHUNK_LOG
    victim = cluster.worker_address("victim")

    def logged():
        return log.read_text().splitlines()[1:] if log.exists() else []

    _wait("chunks 0-3 written and logged", lambda: len(logged()) == hold)
    _wait("a chunk in flight on the victim", lambda: bool(cluster.client.processing().get(victim)))
    finished = {p.name: p.stat().st_ino for _, _, p in sweep_table.parts(out / "runs")}
    assert len(finished) == hold
    cluster.procs["victim"].send_signal(signal.SIGKILL)
    cluster.procs["victim"].wait()
    (cluster.gate / "open").touch()
    path = run.value()

    attempts = {}
    for line in (cluster.gate / "attempts.log").read_text().splitlines():
        chunk = line.split()[0]
        attempts[chunk] = attempts.get(chunk, 0) + 1
    assert all(attempts[f"{k}-{k + 1}"] == 1 for k in range(hold)), attempts   # no finished chunk ran again
    assert sorted(attempts) == sorted(f"{k}-{k + 1}" for k in range(10))
    assert any(n > 1 for n in attempts.values()), attempts                     # the victim's chunk ran again
    assert {p.name: p.stat().st_ino for _, _, p in sweep_table.parts(path)
            if p.name in finished} == finished                               # ... and no part was rewritten
    ranges = [tuple(line.split(",")[:2]) for line in logged()]
    assert sorted(ranges, key=lambda r: int(r[0])) == [(str(k), str(k + 1)) for k in range(10)]
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["complete"] and "keep" in manifest["workers"]
    assert sum(w["chunks"] for w in manifest["workers"].values()) == 10
    for w in manifest["workers"].values():  # per worker name: its chunks' timings
        assert 0 < w["mean_chunk_seconds"] <= w["slowest_chunk_seconds"] and w["c_seconds"] <= w["cpu_seconds"]
    assert manifest["chunk_log"] == sweep.CHUNK_LOG
    local = sweep.run_sweep(study, tmp_path / "local", progress=False, lib=lib)
    _same(_rows(study, path), _rows(study, local))
