"""`moo serve`: a web app to try the policy by hand (FastAPI + uvicorn, the ``serve`` extra).

    moo serve                          # http://127.0.0.1:8765, files in a temporary folder
    moo serve --port 9000 --workdir out/serve

One page: choose or randomise a scene (split, verb, objects, seed, variant) or type an instruction
in free text ("understood: ..."), see its first frame, say which object(s) by the instruction's
descriptions (text), by clicking them on the first frame (the mask's dots: first click 1.0,
second 0.5) or by uploading exemplar crops (image), run the policy (default the shipped MOO) and
watch the rollout with the grounding drawn in and the verdict. Everything goes through
:func:`openmoo.run.run_instruction`; the simulator runs in a child process (:mod:`openmoo.serve.sim`),
one episode at a time. In Python:

    from openmoo.serve import create_app
    app = create_app(workdir="out/serve")      # a FastAPI app, e.g. for starlette's TestClient

fastapi, uvicorn and python-multipart are imported only here, when the app is made.
"""

from __future__ import annotations

from pathlib import Path

EXTRA = 'pip install -e ".[serve]"'
DEFAULT_HOST, DEFAULT_PORT = "127.0.0.1", 8765


def _require_extra() -> None:
    import importlib.util

    missing = [m for m, mod in (("fastapi", "fastapi"), ("uvicorn", "uvicorn"), ("python-multipart", "python_multipart"))
               if importlib.util.find_spec(mod) is None and not (mod == "python_multipart" and importlib.util.find_spec("multipart"))]
    if missing:
        raise RuntimeError(f"the web app needs {', '.join(missing)} (not installed): {EXTRA}")


def create_app(workdir: str | Path | None = None, policy: str = "moo"):
    """The FastAPI app (see :mod:`openmoo.serve.app`); ``workdir`` None: a temporary folder. Its
    simulator process is started with spawn: a script that makes the app keeps its top level under
    ``if __name__ == "__main__":``."""
    _require_extra()
    from openmoo.serve.app import create_app as make

    return make(workdir, policy)


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, workdir: str | Path | None = None, policy: str = "moo") -> int:
    """Run the app with uvicorn until interrupted (Ctrl-C)."""
    _require_extra()
    import os
    import socket

    import uvicorn

    try:  # say which flag to change before anything starts (uvicorn would only log it)
        with socket.create_server((host, port)):
            pass
    except OSError as e:
        why = os.strerror(e.errno) if e.errno else str(e)
        raise ValueError(f"--host {host} --port {port}: cannot listen there ({why}); choose another --port, or a --host of this machine") from None
    app = create_app(workdir, policy)
    where = app.state.moo.workdir
    print(f"moo serve: http://{host}:{port}/  (files in {where}{'' if workdir else ', removed on exit'}; Ctrl-C stops)", flush=True)
    uvicorn.run(app, host=host, port=port, log_level="warning")
    return 0


__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "EXTRA", "create_app", "serve"]
