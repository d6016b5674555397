"""Run a slot function over jobs on local worker processes or on a Ray cluster, results as they finish.

    from openmoo.parallel import unordered
    unordered(fn, jobs, workers=2, initializer=init, initargs=args)                        # spawn processes here
    unordered(fn, jobs, workers=2, initializer=init, initargs=args, ray="local")           # a Ray instance started here
    unordered(fn, jobs, workers=32, initializer=init, initargs=args, ray="ray://head:10001")  # a Ray cluster
    each(fn, jobs, workers=1, initializer=init, initargs=args)                             # one worker: in this process

``fn(job)`` and ``initializer(*initargs)`` are module-level functions (they travel by name, so every
worker needs openmoo installed). Each worker runs the initializer once, then jobs one at a time,
keeping what they leave in its process (renderers, policies). ``ray`` says which engine:

    None                 local processes (``multiprocessing``, spawn: torch and EGL do not survive fork)
    "local"              a Ray instance started in this process with ``workers`` CPUs (``ray.init(address="local")``)
    anything else        the address of a running cluster, given to ``ray.init(address=...)``: "auto" on one of its
                         nodes, "ray://HEAD:10001" from outside it, "HEAD:6379"

A process that already holds a Ray connection (a test's, a notebook's) keeps using it. On Ray each
worker is an actor asking for one CPU; an actor whose process dies (killed, out of memory, its node
lost) is started again, initializer included, and once it answers the jobs it held are run again,
up to ``RETRIES`` times each: slot functions must be safe to run twice, which ours are (a job's
outcome depends on its seeds alone, and on Ray only the driver writes results). Ray is an optional
extra: ``pip install -e ".[ray]"``.
"""

from __future__ import annotations

import collections
import multiprocessing as mp
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

RAY_LOCAL = "local"
RETRIES = 3  # runs of a job whose worker was lost, beyond the first
IN_FLIGHT = 2  # jobs queued on each Ray worker, so it never waits for the driver between two
RESTART_TIMEOUT_S = 600.0  # how long a lost Ray worker may take to come back before the run gives up
# The driver's rendering and thread settings go to every Ray worker, so that it renders and threads as a
# local worker (which inherits the driver's environment) would; unset ones keep the node's own.
FORWARDED_ENV = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "LP_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "HF_HUB_OFFLINE")


def unordered(fn: Callable, jobs: Iterable, workers: int, initializer: Callable | None = None, initargs: tuple = (),
              ray: str | None = None, chunksize: int = 1, label: Callable = repr) -> Iterator:
    """``fn(job)`` for every job on ``workers`` workers, yielded in the order they finish.
    ``chunksize`` is the local pool's (jobs handed to a process at once); ``label(job)`` names a job
    in what Ray's side says about lost workers ("slot 17")."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    jobs = list(jobs)
    if not jobs:
        return
    if ray is None:
        with mp.get_context("spawn").Pool(workers, initializer=initializer, initargs=initargs) as pool:
            yield from pool.imap_unordered(fn, jobs, chunksize=chunksize)
            pool.close()
            pool.join()
    else:
        yield from _on_ray(fn, jobs, min(workers, len(jobs)), initializer, initargs, ray, label)


def each(fn: Callable, jobs: list, workers: int, initializer: Callable, initargs: tuple = (), ray: str | None = None,
         label: Callable = repr) -> Iterator:
    """:func:`unordered`, except that one worker (or one job) without Ray runs here, in this process,
    after ``initializer(*initargs)``: no pool to spawn for a single episode. No jobs: nothing runs."""
    if not jobs:
        return
    if ray is None and (workers <= 1 or len(jobs) == 1):
        initializer(*initargs)
        yield from map(fn, jobs)
    else:
        yield from unordered(fn, jobs, min(workers, len(jobs)), initializer=initializer, initargs=initargs, ray=ray, label=label)


# Where a Ray worker writes a file before reading its bytes back: memory where there is a tmpfs (that
# copy needs no sync to disk; the driver's does).
SCRATCH = "/dev/shm" if os.access("/dev/shm", os.W_OK) else None


def returned_file(target: str | Path, write: Callable[[Path], Path]) -> tuple[str, bytes]:
    """What a remote worker sends back for a file that belongs at ``target`` on the driver:
    ``write(folder)`` writes it into a scratch folder of this worker and returns its path."""
    with tempfile.TemporaryDirectory(dir=SCRATCH) as scratch:
        return str(target), write(Path(scratch)).read_bytes()


def write_returned(files: Iterable[tuple[str, bytes]]) -> None:
    """Write the files a remote worker sent back as (path, bytes), in order, each atomically: a
    temporary name beside it, fsync, rename (a killed driver leaves no half-written file)."""
    for name, data in files:
        path = Path(name)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)


# ------------------------------------------------------------------------------ Ray
def import_ray():
    try:
        import ray
    except ImportError:
        raise RuntimeError('the Ray engine (--ray) needs Ray: pip install -e ".[ray]" (or pip install "ray[default]>=2.40")') from None
    return ray


def connect(address: str, workers: int):
    """The ``ray`` module, connected: to the running instance this process holds, to a new local one
    with ``workers`` CPUs (``address`` "local"), or to the cluster at ``address``."""
    ray = import_ray()
    if not ray.is_initialized():
        if address == RAY_LOCAL:
            ray.init(address=RAY_LOCAL, num_cpus=workers, include_dashboard=False)
        else:
            ray.init(address=address)
    return ray


class Worker:
    """One Ray actor: the initializer once, then jobs, keeping what they leave in its process."""

    def __init__(self, initializer: Callable | None, initargs: tuple):
        if initializer is not None:
            initializer(*initargs)

    def run(self, fn: Callable, job):
        return fn(job)

    def ready(self) -> bool:
        return True


def _wait_until_back(ray, actor, timeout: float) -> None:
    """Block until a lost actor answers again. Ray restarts it (max_restarts=-1), but a job sent
    while it restarts fails at once unrun ("the actor is restarting"); on a slow host that window
    would use up a job's retries without the job ever running."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            ray.get(actor.ready.remote(), timeout=max(1.0, min(30.0, deadline - time.monotonic())))
            return
        except (ray.exceptions.RayActorError, ray.exceptions.ActorUnavailableError, ray.exceptions.GetTimeoutError) as e:
            if getattr(e, "actor_init_failed", False):
                raise
            if time.monotonic() >= deadline:
                raise RuntimeError(f"ray: a lost worker did not come back within {timeout:.0f} s (is its node gone, "
                                   "or the cluster out of CPUs?)") from e
            time.sleep(0.2)


def _on_ray(fn: Callable, jobs: list, workers: int, initializer: Callable | None, initargs: tuple, address: str,
            label: Callable) -> Iterator:
    ray = connect(address, workers)
    env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
    # max_restarts=-1: a lost actor always comes back (on another node if its own is gone); the driver,
    # not Ray, runs its jobs again, so that it can say so and give up on a job that keeps killing its worker
    actor = ray.remote(Worker).options(num_cpus=1, max_restarts=-1, max_task_retries=0, runtime_env={"env_vars": env})
    actors = [actor.remote(initializer, initargs) for _ in range(workers)]
    todo = collections.deque(enumerate(jobs))
    running: dict = {}  # object ref -> (actor, job index, job)
    lost = collections.Counter()

    def submit(a) -> None:
        if todo:
            i, job = todo.popleft()
            running[a.run.remote(fn, job)] = (a, i, job)

    try:
        for a in actors:
            for _ in range(IN_FLIGHT):
                submit(a)
        while running:
            [ref], _ = ray.wait(list(running), num_returns=1)
            a, i, job = running.pop(ref)
            try:
                result = ray.get(ref)
            except (ray.exceptions.RayActorError, ray.exceptions.ActorUnavailableError) as e:
                if getattr(e, "actor_init_failed", False):  # the initializer raised: running it again would too
                    raise
                lost[i] += 1
                if lost[i] > RETRIES:
                    raise RuntimeError(f"{label(job)} lost its Ray worker {lost[i]} times; giving up") from e
                print(f"ray: a worker was lost during {label(job)}; running it again ({lost[i]}/{RETRIES})", file=sys.stderr, flush=True)
                todo.appendleft((i, job))
                _wait_until_back(ray, a, RESTART_TIMEOUT_S)
            else:
                yield result
            submit(a)
    finally:
        for a in actors:
            ray.kill(a)


__all__ = ["FORWARDED_ENV", "RAY_LOCAL", "RESTART_TIMEOUT_S", "RETRIES", "connect", "import_ray", "returned_file", "unordered", "write_returned"]
