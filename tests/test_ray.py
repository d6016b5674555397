"""The Ray engine (openmoo/parallel.py) on one local Ray instance with 2 CPUs, shared by the module:
the same episode files as local workers, byte for byte, also after a worker is killed mid-run and
after the driver is killed and the command run again; evaluation gives the local records."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from openmoo.data import Dataset, check, collect, make_plan  # noqa: E402
from openmoo.data.format import EPISODE_DIR  # noqa: E402
from openmoo.evaluate import evaluate  # noqa: E402
from openmoo.parallel import RAY_LOCAL, RETRIES, connect, unordered  # noqa: E402

EPISODES = 4
SEED = 11


@pytest.fixture(scope="module")
def cluster():
    connect(RAY_LOCAL, 2)  # what `moo collect --ray --workers 2` starts
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


@pytest.fixture(scope="module")
def plan():
    return make_plan(["pick"], "train", None, seed=SEED)


@pytest.fixture(scope="module")
def local(tmp_path_factory, plan):
    """The reference: the same plan on 2 local worker processes."""
    root = tmp_path_factory.mktemp("local") / "pick"
    collect(root, plan, EPISODES, workers=2, progress=False)
    return root


def files(root: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((root / EPISODE_DIR).iterdir())}


def assert_same_dataset(root: Path, local: Path) -> None:
    got, want = files(root), files(local)
    assert sorted(got) == sorted(want) == [f"{k:06d}.zip" for k in range(EPISODES)]
    for name in want:
        assert got[name] == want[name], f"{name} differs from the local workers' file"
    assert json.loads((root / "dataset.json").read_text())["plan"] == json.loads((local / "dataset.json").read_text())["plan"]
    assert check(root) == []


def test_ray_collection_writes_the_local_files_byte_for_byte(cluster, plan, local, tmp_path):
    st = collect(tmp_path / "ray", plan, EPISODES, workers=2, progress=False, ray=RAY_LOCAL)
    assert st["episodes"] == EPISODES and st["slots"] == EPISODES
    assert_same_dataset(tmp_path / "ray", local)
    assert not list((tmp_path / "ray" / EPISODE_DIR).glob("*.tmp*"))


def _parent(pid: int) -> int:
    status = Path(f"/proc/{pid}/status").read_text()
    return int(status.split("PPid:")[1].split()[0])


def _busy_ray_workers() -> list[int]:
    """This test's Ray actors that are running a job right now (Ray titles them so): processes under
    the module's Ray instance, which this process started, never another Ray on the machine."""
    pids = []
    for d in Path("/proc").iterdir():
        try:
            if d.name.isdigit() and (d / "cmdline").read_bytes().startswith(b"ray::Worker.run"):
                pid = ancestor = int(d.name)
                for _ in range(3):  # worker -> raylet -> this process
                    ancestor = _parent(ancestor)
                    if ancestor == os.getpid():
                        pids.append(pid)
                        break
        except (OSError, ValueError, IndexError):  # a process that ended while being read
            pass
    return pids


@pytest.mark.skipif(not Path("/proc/self/cmdline").exists(), reason="finds Ray's worker processes through /proc")
def test_a_worker_killed_mid_run_is_replaced_and_its_slot_run_again(cluster, plan, local, tmp_path, capsys):
    root = tmp_path / "ray"
    killed: list[int] = []
    done = threading.Event()

    def kill_one() -> None:  # once the first episode is back, SIGKILL a worker in the middle of its next slot
        while not done.is_set() and not killed:
            busy = _busy_ray_workers() if list((root / EPISODE_DIR).glob("*.zip")) else []
            if busy:
                os.kill(busy[0], signal.SIGKILL)
                killed.append(busy[0])
            time.sleep(0.005)

    watcher = threading.Thread(target=kill_one, daemon=True)
    watcher.start()
    try:
        st = collect(root, plan, EPISODES, workers=2, progress=False, ray=RAY_LOCAL)
    finally:
        done.set()
        watcher.join()
    assert killed, "no worker was seen running a slot after the first episode"
    assert "ray: a worker was lost during slot " in capsys.readouterr().err
    assert st["episodes"] == EPISODES
    assert_same_dataset(root, local)


def test_killed_driver_then_the_same_command_again_completes_the_dataset(cluster, local, tmp_path):
    root = tmp_path / "ray"
    # a driver of its own, on the module's cluster (the `--ray ADDRESS` path), killed once an episode is in
    cmd = [sys.executable, "-m", "openmoo.cli", "collect", "--out", str(root), "--skills", "pick", "--episodes", str(EPISODES),
           "--seed", str(SEED), "--workers", "2", "--ray", cluster]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None and not list((root / EPISODE_DIR).glob("*.zip")):
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n = len(list((root / EPISODE_DIR).glob("*.zip")))
    assert 1 <= n < EPISODES, f"the driver ended with {proc.returncode} after writing {n} episodes"
    Dataset(root)  # every file the killed driver wrote is complete
    from openmoo.cli import main

    assert main(["collect", "--out", str(root), "--skills", "pick", "--episodes", str(EPISODES), "--seed", str(SEED),
                 "--workers", "2", "--ray", cluster]) == 0
    assert_same_dataset(root, local)


def test_a_job_that_keeps_killing_its_worker_is_given_up_after_the_retries(cluster, tmp_path, capsys):
    marker = tmp_path / "ran"

    def die_on_first_run(job):  # pickled by value: the test's own function, nothing the workers must import
        name, kills = job
        runs = marker / name
        runs.mkdir(parents=True, exist_ok=True)
        n = len(list(runs.iterdir()))
        (runs / str(n)).touch()
        if n < kills:
            os.kill(os.getpid(), signal.SIGKILL)
        return name, n

    out = dict(unordered(die_on_first_run, [("a", 0), ("b", 1), ("c", 0)], workers=2, ray=RAY_LOCAL))
    # each job comes back once; b from its second run (its first killed the worker), and a job that
    # shared b's worker may have run twice too (its answer died with the process)
    assert sorted(out) == ["a", "b", "c"] and out["b"] == 1
    assert "lost during ('b', 1); running it again (1/3)" in capsys.readouterr().err
    with pytest.raises(RuntimeError, match=f"lost its Ray worker {RETRIES + 1} times"):
        list(unordered(die_on_first_run, [("d", 99)], workers=1, ray=RAY_LOCAL))


class _Restarting:
    """A stand-in for a Ray actor that is restarting: its first ``unavailable`` calls fail unrun."""

    def __init__(self, unavailable: int):
        self.calls, self.unavailable = 0, unavailable
        self.ready = self

    def remote(self):
        self.calls += 1
        if self.calls <= self.unavailable:
            return ray.exceptions.ActorUnavailableError("The actor is restarting.", None)
        return True


class _Get:
    exceptions = ray.exceptions

    @staticmethod
    def get(ref, timeout=None):
        if isinstance(ref, Exception):
            raise ref
        return ref


def test_a_lost_worker_is_waited_for_before_a_job_is_sent_to_it_again(monkeypatch):
    """Jobs sent to a restarting actor fail unrun; on a slow host that window used to eat a job's
    retries ("lost its Ray worker 4 times") although the job ran once."""
    from openmoo import parallel

    monkeypatch.setattr(parallel.time, "sleep", lambda s: None)
    actor = _Restarting(unavailable=25)
    parallel._wait_until_back(_Get, actor, timeout=60)
    assert actor.calls == 26  # returned on the first answer, after every refusal
    with pytest.raises(RuntimeError, match="did not come back within 0 s"):
        parallel._wait_until_back(_Get, _Restarting(unavailable=10**9), timeout=0)


def test_ray_evaluation_gives_the_local_records_and_brings_the_videos_back(cluster, tmp_path):
    def records(out: Path) -> list[dict]:
        rows = [json.loads(x) for x in (out / "episodes.jsonl").read_text().splitlines()]
        return sorted(({k: v for k, v in r.items() if k not in ("seconds", "video")} for r in rows), key=lambda r: r["k"])

    kw = dict(policy="expert", skills=["pick"], splits=["seen"], episodes=2, videos=1, progress=False)
    here = evaluate(**kw, out=tmp_path / "local")
    there = evaluate(**kw, out=tmp_path / "ray", workers=2, ray=RAY_LOCAL)
    assert records(tmp_path / "ray") == records(tmp_path / "local") and len(records(tmp_path / "local")) == 2
    assert there["cells"] == here["cells"]
    videos = [json.loads(x).get("video") for x in (tmp_path / "ray" / "episodes.jsonl").read_text().splitlines()]
    assert any(videos) and all(Path(v).parent == tmp_path / "ray" / "videos" and Path(v).stat().st_size > 1000 for v in videos if v)


def test_without_ray_installed_the_error_names_the_extra_before_any_file(plan, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as where it is not installed
    with pytest.raises(RuntimeError, match=r'pip install -e "\.\[ray\]"'):
        collect(tmp_path / "ds", plan, 1, ray=RAY_LOCAL, progress=False)
    assert not (tmp_path / "ds").exists()


def test_the_engine_benchmark_prints_both_engines_and_compares_their_files(cluster, capsys):
    """`moo bench-dataset --ray ADDRESS`: a row per engine, their ratio, and whether the files were identical."""
    from openmoo.cli import main

    assert main(["bench-dataset", "--ray", cluster, "--episodes", "2", "--workers", "2", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert [r["engine"] for r in rep["rows"]] == ["local", "ray"] and all(r["episodes"] == 2 for r in rep["rows"])
    assert rep["identical_files"] is True and rep["ray_over_local"] > 0
