"""The simulator side of `moo serve`: one spawned process that renders scenes and runs episodes.

MuJoCo renders through one EGL context per process (:mod:`openmoo.sim.render`), and an EGL context
is current in one thread at a time: a second thread that renders fails with ``EGL_BAD_ACCESS``,
and so does any new thread of a process that has already rendered (a test session). The server's
threads therefore never render; a child process started with the spawn method does, one call at a
time over a pipe, and keeps its imports, policy and detector warm between calls.

    worker = SimWorker()
    worker.start()
    info = worker.call("scene", instruction="pick purple eggplant", seed=0, variant="default", distractors=None,
                       policy="moo", png="WORKDIR/scenes/ID/first.png")
    result = worker.call("episode", instruction=..., video="WORKDIR/runs/ID/video.mp4", clicks=[(38, 56)], ...)
    worker.close()

A call that raises ValueError in the child (the project's errors for bad input) raises
:class:`InputError` here with the child's message; anything else, or the child dying, raises
:class:`WorkerError`.
"""

from __future__ import annotations

import functools
import multiprocessing as mp
import threading
import traceback

VIDEO_SIZE = 320  # the first frame is shown at the video's size (run_instruction's default video_size)


class InputError(ValueError):
    """The simulator refused the call's input (unknown object, bad role, ...): the user's to fix."""


class WorkerError(RuntimeError):
    """The simulator process failed or stopped."""


# ------------------------------------------------------------------------------ run in the child
@functools.cache
def _image_size(policy: str) -> int:
    from openmoo.episode import make_agent

    return make_agent(policy).image_size


def _warm(policy: str) -> dict:
    """Import what episodes need and load the policy, so the first request does not pay for it."""
    import importlib

    importlib.import_module("openmoo.run")  # torch, the policy classes, the simulator
    return {"image_size": _image_size(policy)}


def _scene(instruction: str, seed: int, variant: str, distractors: list[str] | None, policy: str, png: str) -> dict:
    """The scene :func:`openmoo.run.run_instruction` builds for the same arguments, at reset: its first
    frame as a PNG (at the video's size) and the objects in it. Deterministic in its arguments, so
    the episode run later starts from exactly this frame."""
    from openmoo.catalog import load_catalog
    from openmoo.instruction import parse
    from openmoo.run import scene_env, scene_options
    from openmoo.video import save_png

    ins = parse(instruction)
    catalog = load_catalog()
    options = scene_options(ins, catalog, distractors)
    env = scene_env(ins, catalog, variant, _image_size(policy))
    try:
        _, info = env.reset(seed=seed, options=options)
        save_png(png, env.render_video_frame(VIDEO_SIZE))
    finally:
        env.close()
    return {"objects": info["objects"], "targets": info["targets"], "split": info["split"], "image_size": env.image_size,
            "frame_size": VIDEO_SIZE}


def _episode(instruction: str, seed: int, variant: str, distractors: list[str] | None, policy: str, video: str,
             clicks: list | None = None, image_queries: list[str] | None = None) -> dict:
    """One episode through :func:`openmoo.run.run_instruction` (the video and its first-frame PNG
    beside it, grounding drawn in)."""
    from openmoo.run import run_instruction

    return run_instruction(instruction, policy=policy, seed=seed, distractors=distractors, variant=variant, video=video,
                           video_size=VIDEO_SIZE, clicks=clicks, image_queries=image_queries, strict=True)


CALLS = {"warm": _warm, "scene": _scene, "episode": _episode}


def _main(conn) -> None:
    """The child's loop: (name, kwargs) in, (status, value) out, until the pipe closes or None."""
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        name, kwargs = msg
        try:
            reply = ("ok", CALLS[name](**kwargs))
        except ValueError as e:  # InstructionError, CatalogError, DetectorError, CheckpointError, ...: bad input
            reply = ("input", str(e))
        except Exception as e:  # a bug: the traceback goes to the server's console, the message to the page
            traceback.print_exc()
            reply = ("internal", f"{type(e).__name__}: {e}")
        conn.send(reply)


# ------------------------------------------------------------------------------ the server's handle
class SimWorker:
    """The child process and its pipe; :meth:`call` runs one call at a time (others wait)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._proc = self._conn = None

    def start(self) -> None:
        with self._lock:
            self._ensure()

    def _ensure(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        self._proc = ctx.Process(target=_main, args=(child,), name="moo-serve-sim", daemon=True)
        self._proc.start()
        child.close()
        self._conn = parent

    def call(self, name: str, wait: float | None = None, **kwargs):
        """Run CALLS[name](**kwargs) in the child; ``wait``: seconds to wait for an earlier call."""
        if not self._lock.acquire(timeout=-1 if wait is None else wait):
            raise WorkerError("the simulator is busy with another request; try again in a moment")
        try:
            self._ensure()
            try:
                self._conn.send((name, kwargs))
                status, value = self._conn.recv()
            except (EOFError, OSError, BrokenPipeError):
                code = self._proc.exitcode if self._proc is not None else None
                self._proc = None  # the next call starts a fresh one
                raise WorkerError(f"the simulator process stopped (exit code {code}; its error is on the server's console); the next "
                                  "request starts a new one") from None
        finally:
            self._lock.release()
        if status == "ok":
            return value
        raise (InputError if status == "input" else WorkerError)(value)

    def close(self) -> None:
        """End the child now (an episode in flight is abandoned: its caller gets WorkerError)."""
        proc, conn = self._proc, self._conn
        self._proc = None
        if proc is None:
            return
        proc.terminate()
        proc.join(5)
        if proc.is_alive():
            proc.kill()
            proc.join(5)
        if conn is not None:
            conn.close()
