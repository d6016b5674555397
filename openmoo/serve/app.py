"""The `moo serve` web app (FastAPI): one page to choose a scene, say which object, run a policy and
watch the rollout.

    GET  /                      the page (static/index.html, app.js, app.css)
    GET  /api/options           splits, verbs, variants, policies, the objects each verb can take per split
    GET  /api/random?split=&verb=   a random instruction of that verb from that split, and a seed
    POST /api/scene             JSON {instruction (a template or free text) | verb + objects, seed, variant, distractors}
                                -> the scene's id, "understood: ...", the nouns mapped to catalog categories
                                ({"duck": "rubber duck"}), its first frame's URL and objects
    POST /api/run               multipart form: scene, modality (text | click | image), clicks "x,y;x,y"
                                (pixels of the policy's first frame), image1/image2 (PNG/JPEG exemplars), policy
                                -> 202 {run}; 409 while another episode runs
    GET  /api/runs/ID           running | done (verdict, steps, grounding, video) | error (message)
    GET  /scenes/ID/first.png   GET /runs/ID/video.mp4   GET /runs/ID/video.png   (generated ids only)

Errors are JSON ``{"error": message}`` with 400 (bad value), 404, 409 (busy) or 413 (too large).
The app writes only under its work folder: ``scenes/ID/`` and ``runs/ID/``, named by ids it made.
"""

from __future__ import annotations

import json
import random
import re
import shutil
import tempfile
import threading
import time
import uuid
from contextlib import asynccontextmanager
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse, Response
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException as StarletteHTTPException

from openmoo.serve.checks import (
    MAX_BODY_BYTES,
    MAX_JSON_BYTES,
    MAX_SIDE,
    MAX_UPLOAD_BYTES,
    MIN_SIDE,
    RequestError,
    check_choice,
    check_clicks,
    check_image,
    check_seed,
    check_text,
    parse_form,
)
from openmoo.serve.sim import InputError, SimWorker, WorkerError

SCENE_SPLITS = ("train", "unseen_object", "unseen_category")  # the paper's splits, as the page offers them
MODALITIES = ("text", "click", "image")
ID = re.compile(r"[0-9a-f]{32}")  # uuid4().hex: the only names a request can reach files by
SCENE_FILES = {"first.png": "image/png"}
RUN_FILES = {"video.mp4": "video/mp4", "video.png": "image/png"}
STATIC = {"app.js": "text/javascript", "app.css": "text/css"}
MAX_KEPT = 200  # scenes and runs remembered (their files stay in the work folder)


@dataclass
class Scene:
    id: str
    instruction: str  # canonical
    skill: str
    objects: tuple[str, ...]  # the instruction's, in role order
    seed: int
    variant: str
    distractors: list[str] | None
    policy: str
    image_size: int
    info: dict  # what the simulator reported: objects in the scene, split, frame size

    def to_json(self) -> dict:
        return {"scene": self.id, "instruction": self.instruction, "verb": self.skill, "objects": list(self.objects), "seed": self.seed,
                "variant": self.variant, "distractors": self.distractors, "image": f"/scenes/{self.id}/first.png",
                "image_size": self.image_size, "frame_size": self.info["frame_size"], "split": self.info["split"],
                "scene_objects": [o["name"] for o in self.info["objects"]]}


@dataclass
class Run:
    id: str
    scene: Scene
    modality: str
    policy: str
    started: float = field(default_factory=time.time)
    state: str = "running"  # running | done | error
    seconds: float | None = None
    result: dict | None = None
    error: str | None = None

    def to_json(self) -> dict:
        out = {"run": self.id, "state": self.state, "scene": self.scene.id, "instruction": self.scene.instruction, "modality": self.modality,
               "policy": self.policy, "elapsed": round((self.seconds if self.seconds is not None else time.time() - self.started), 1)}
        if self.error is not None:
            out["error"] = self.error
        if self.result is not None:
            r = self.result
            out["verdict"] = {k: r[k] for k in ("success", "reason", "steps", "failure", "not_found")}
            out["grounding"] = {k: r[k] for k in ("queries", "clicks", "detections") if k in r}
            out["first_frame"] = f"/runs/{self.id}/video.png" if "first_frame" in r else None
            out["video"] = f"/runs/{self.id}/video.mp4" if "video" in r else None
        return out


class AppState:
    """Everything the app holds: its folder, the simulator process, scenes and runs by id, the run slot."""

    def __init__(self, workdir: str | Path | None, policy: str):
        self.owns_workdir = workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="moo-serve-") if workdir is None else workdir).resolve()
        self.workdir.mkdir(parents=True, exist_ok=True)
        self.policy = policy
        self.worker = SimWorker()
        self.scenes: dict[str, Scene] = {}
        self.runs: dict[str, Run] = {}
        self.run_slot = threading.Lock()  # held while an episode runs: one at a time
        self.current: str | None = None
        self._understand = threading.Lock()

    # ---------------------------------------------------------------- catalog and names
    def options(self) -> dict:
        from openmoo.catalog import load_catalog
        from openmoo.instruction import EXAMPLES, TEMPLATES
        from openmoo.sim.skills import SKILLS
        from openmoo.sim.variants import VARIANTS

        catalog = load_catalog()
        objects = {split: {skill: [[o.name for o in self._eligible(catalog, skill, k, split)] for k in range(len(SKILLS[skill].roles))]
                           for skill in TEMPLATES} for split in SCENE_SPLITS}
        return {"splits": list(SCENE_SPLITS), "verbs": [{"verb": s, "template": t, "example": EXAMPLES[s], "objects": len(SKILLS[s].roles)}
                                                        for s, t in TEMPLATES.items()],
                "variants": list(VARIANTS), "policies": self.policies(), "policy": self.policy, "modalities": list(MODALITIES),
                "objects": objects, "upload": {"max_bytes": MAX_UPLOAD_BYTES, "min_side": MIN_SIDE, "max_side": MAX_SIDE,
                                               "types": ["image/png", "image/jpeg"]}}

    @staticmethod
    def policies() -> list[str]:
        from openmoo.policy import shipped_policies

        return shipped_policies() + ["expert"]

    @staticmethod
    def _eligible(catalog, skill: str, k: int, split: str) -> list:
        """Objects for role ``k`` of ``skill`` in ``split``; as in the simulator's layout, a second
        role with none in the split (e.g. no container there) takes the training objects'."""
        from openmoo.sim.skills import SKILLS

        role = SKILLS[skill].roles[k]
        pool = catalog.eligible(skill, role, split)
        if not pool and k > 0:
            pool = catalog.eligible(skill, role, "core")
        return pool

    def random_instruction(self, split: str, verb: str) -> dict:
        from openmoo.catalog import load_catalog
        from openmoo.instruction import TEMPLATES, make
        from openmoo.sim.skills import SKILLS

        check_choice("split", split, SCENE_SPLITS)
        check_choice("verb", verb, tuple(TEMPLATES))
        catalog, rng = load_catalog(), random.Random()

        chosen: list[str] = []
        for k in range(len(SKILLS[verb].roles)):
            pool = [o.name for o in self._eligible(catalog, verb, k, split) if o.name not in chosen]
            if not pool:
                raise RequestError(f"no object in split {split!r} can be object {k + 1} of {verb}")
            chosen.append(rng.choice(pool))
        return {"instruction": make(verb, *chosen).text, "verb": verb, "objects": chosen, "split": split, "seed": rng.randrange(100_000)}

    # ---------------------------------------------------------------- scenes
    def scene(self, body: dict) -> dict:
        from openmoo.catalog import load_catalog
        from openmoo.catalog_nouns import understand_in_catalog
        from openmoo.instruction import TEMPLATES, InstructionError, make
        from openmoo.sim.variants import VARIANTS

        if not isinstance(body, dict):
            raise RequestError("the scene request is a JSON object: {instruction, seed, variant} or {verb, objects, seed, variant}")
        unknown = set(body) - {"instruction", "verb", "objects", "seed", "variant", "distractors", "policy"}
        if unknown:
            raise RequestError(f"unknown field(s) {', '.join(sorted(unknown))}; valid: instruction, verb, objects, seed, variant, "
                               "distractors, policy")
        seed = check_seed(body.get("seed", 0))
        variant = check_choice("variant", body.get("variant", "default"), tuple(VARIANTS))
        policy = check_choice("policy", body.get("policy", self.policy), tuple(self.policies()))
        try:
            if "verb" in body or "objects" in body:
                verb = check_choice("verb", body.get("verb"), tuple(TEMPLATES))
                objects = body.get("objects")
                if not isinstance(objects, list) or not all(isinstance(o, str) for o in objects):
                    raise RequestError(f"objects: a list of object names, e.g. {['purple eggplant']}")
                text = make(verb, *objects).text
            else:
                text = check_text("instruction", body.get("instruction"), "pick purple eggplant")
            catalog = load_catalog()
            with self._understand:  # the free-text encoder loads once
                reading = understand_in_catalog(text, catalog)  # "duck" -> "rubber duck": the catalog's words for the detector
            understood = reading.understood
        except InstructionError as e:
            raise RequestError(f"instruction: {e}") from None
        distractors = body.get("distractors") or None
        if distractors is not None:
            if isinstance(distractors, str):
                distractors = [d.strip() for d in distractors.split(",") if d.strip()]
            if not isinstance(distractors, list) or not all(isinstance(d, str) and d.strip() for d in distractors) or len(distractors) > 6:
                raise RequestError("distractors: a list of up to 6 object names, e.g. ['red soda can', 'blue candle']")
            try:
                in_scene = {catalog.get(o).id for o in understood.objects}
                for d in distractors:
                    oid = catalog.get(d).id
                    if oid in in_scene:
                        raise RequestError(f"distractors: {d!r} is already in the scene; a scene holds each object once")
                    in_scene.add(oid)
            except ValueError as e:
                if isinstance(e, RequestError):
                    raise
                raise RequestError(f"distractors: {e}") from None
        if self.run_slot.locked():
            raise RequestError(f"an episode is running (run {self.current}); show a new scene when it has ended", 409)
        sid = uuid.uuid4().hex
        folder = self._folder("scenes", sid)
        try:
            info = self.worker.call("scene", wait=60, instruction=understood.text, seed=seed, variant=variant, distractors=distractors,
                                    policy=policy, png=str(folder / "first.png"))
        except InputError as e:
            shutil.rmtree(folder, ignore_errors=True)
            raise RequestError(f"scene: {e}") from None
        except WorkerError as e:
            shutil.rmtree(folder, ignore_errors=True)
            raise RequestError(str(e), 503) from None
        s = Scene(sid, understood.text, understood.skill, understood.objects, seed, variant, distractors, policy, info["image_size"], info)
        self._remember(self.scenes, sid, s)
        return s.to_json() | {"understood": str(reading), "nouns": dict(reading.nouns)}

    # ---------------------------------------------------------------- runs
    def start_run(self, fields: dict[str, str], files: dict) -> dict:
        unknown = set(fields) - {"scene", "modality", "clicks", "policy"}
        unknown |= set(files) - {"image1", "image2"}
        if unknown:
            raise RequestError(f"unknown field(s) {', '.join(sorted(unknown))}; valid: scene, modality, clicks, policy, image1, image2")
        sid = fields.get("scene", "")
        if not ID.fullmatch(sid) or sid not in self.scenes:
            raise RequestError("scene: no such scene; show a scene first (POST /api/scene) and run it by the id it returns")
        scene = self.scenes[sid]
        modality = check_choice("modality", fields.get("modality", "text"), MODALITIES)
        policy = check_choice("policy", fields.get("policy", scene.policy), tuple(self.policies()))
        if policy == "expert" and modality != "text":
            raise RequestError(f"modality {modality}: the expert reads privileged state, not a mask; choose a policy that reads one "
                               "(moo, vima_like) or the text modality")
        n = len(scene.objects)
        clicks = images = None
        if modality == "click":
            clicks = check_clicks(fields.get("clicks", ""), n, scene.image_size)
        elif fields.get("clicks"):
            raise RequestError(f"clicks: given with modality {modality}; send modality=click to use them")
        if modality == "image":
            missing = [f"image{k + 1}" for k in range(n) if f"image{k + 1}" not in files]
            if missing:
                raise RequestError(f"{', '.join(missing)}: modality image needs one exemplar PNG/JPEG per instruction object "
                                   f"({', '.join(scene.objects)}), in that order")
            if len(files) > n:
                raise RequestError(f"image2: {scene.instruction!r} names one object; send image1 only")
            images = [(f"image{k + 1}", files[f"image{k + 1}"]) for k in range(n)]
            suffixes = [check_image(name, up) for name, up in images]
        elif files:
            raise RequestError(f"{', '.join(sorted(files))}: given with modality {modality}; send modality=image to use them")
        if not self.run_slot.acquire(blocking=False):
            raise RequestError(f"an episode is already running (run {self.current}); one runs at a time: wait for it to end", 409)
        try:
            rid = uuid.uuid4().hex
            folder = self._folder("runs", rid)
            paths = None
            if images is not None:
                paths = []
                for k, ((_, up), suffix) in enumerate(zip(images, suffixes), start=1):
                    path = folder / f"query{k}{suffix}"
                    path.write_bytes(up.data)
                    paths.append(str(path))
            run = Run(rid, scene, modality, policy)
            self._remember(self.runs, rid, run)
            self.current = rid
            kwargs = {"instruction": scene.instruction, "seed": scene.seed, "variant": scene.variant, "distractors": scene.distractors,
                      "policy": policy, "video": str(folder / "video.mp4"), "clicks": clicks, "image_queries": paths}
            threading.Thread(target=self._episode, args=(run, kwargs), name=f"moo-serve-run-{rid[:8]}", daemon=True).start()
        except BaseException:
            self.current = None
            self.run_slot.release()
            raise
        return run.to_json()

    def _episode(self, run: Run, kwargs: dict) -> None:
        """The run's worker thread: the episode in the simulator process, then the slot is free."""
        try:
            run.result = self.worker.call("episode", **kwargs)
            run.state = "done"
        except (InputError, WorkerError) as e:
            run.error, run.state = str(e), "error"
        except Exception as e:  # never leave the slot held
            run.error, run.state = f"{type(e).__name__}: {e}", "error"
        finally:
            run.seconds = time.time() - run.started
            self.current = None
            self.run_slot.release()

    # ---------------------------------------------------------------- files
    def _folder(self, kind: str, oid: str) -> Path:
        folder = self.workdir / kind / oid
        folder.mkdir(parents=True)
        return folder

    @staticmethod
    def _remember(table: dict, key: str, value) -> None:
        table[key] = value
        while len(table) > MAX_KEPT:
            table.pop(next(iter(table)))

    def file(self, kind: str, oid: str, name: str) -> Path | None:
        """A generated file by id and fixed name; None for anything else (-> 404)."""
        table, names = (self.scenes, SCENE_FILES) if kind == "scenes" else (self.runs, RUN_FILES)
        if not ID.fullmatch(oid) or oid not in table or name not in names:
            return None
        path = self.workdir / kind / oid / name
        return path if path.is_file() else None

    def close(self) -> None:
        self.worker.close()
        if self.owns_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status)


async def _read_body(request: Request, limit: int) -> bytes:
    """The request body, refused with 413 past ``limit`` bytes (declared or sent)."""
    length = request.headers.get("content-length")
    if length is not None and (not length.isdigit() or int(length) > limit):
        raise RequestError(f"the request is {length} bytes; at most {limit} ({limit / 1024 / 1024:.1f} MB): exemplars may be at most "
                           f"{MAX_UPLOAD_BYTES / 1024 / 1024:.0f} MB each", 413)
    body = bytearray()
    async for chunk in request.stream():
        body += chunk
        if len(body) > limit:
            raise RequestError(f"the request is over {limit} bytes ({limit / 1024 / 1024:.1f} MB)", 413)
    return bytes(body)


def _static(name: str) -> bytes:
    return resources.files("openmoo.serve").joinpath("static", name).read_bytes()


def create_app(workdir: str | Path | None = None, policy: str = "moo") -> FastAPI:
    """The app; ``workdir`` None: a temporary folder, removed when the app shuts down."""
    state = AppState(workdir, policy)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        state.worker.start()  # spawn now and warm up in the background: the page answers at once
        threading.Thread(target=_warm, args=(state,), name="moo-serve-warm", daemon=True).start()
        try:
            yield
        finally:
            state.close()

    app = FastAPI(title="openmoo", lifespan=lifespan, docs_url=None, redoc_url=None, openapi_url=None)
    app.state.moo = state

    @app.exception_handler(RequestError)
    async def request_error(request: Request, e: RequestError):
        return _error(e.status, str(e))

    @app.exception_handler(StarletteHTTPException)
    async def http_error(request: Request, e: StarletteHTTPException):
        return _error(e.status_code, "not found" if e.status_code == 404 else str(e.detail))

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, e: RequestValidationError):
        return _error(400, "; ".join(f"{'.'.join(map(str, err.get('loc', ())))}: {err.get('msg')}" for err in e.errors()))

    @app.exception_handler(Exception)
    async def internal_error(request: Request, e: Exception):
        return _error(500, f"internal error ({type(e).__name__}: {e}); the server's console has the details")

    @app.get("/", response_class=HTMLResponse)
    def index():
        return HTMLResponse(_static("index.html"))

    @app.get("/static/{name}")
    def static(name: str):
        if name not in STATIC:
            return _error(404, "not found")
        return Response(_static(name), media_type=STATIC[name])

    @app.get("/api/options")
    def options():
        return state.options()

    @app.get("/api/random")
    def random_scene(split: str = "train", verb: str = "pick"):
        return state.random_instruction(split, verb)

    @app.post("/api/scene")
    async def scene(request: Request):
        raw = await _read_body(request, MAX_JSON_BYTES)
        try:
            body = json.loads(raw or b"{}")
        except ValueError as e:
            raise RequestError(f"the scene request is not JSON ({e})") from None
        return await run_in_threadpool(state.scene, body)

    @app.post("/api/run", status_code=202)
    async def run(request: Request):
        fields, files = parse_form(request.headers.get("content-type"), await _read_body(request, MAX_BODY_BYTES))
        return JSONResponse(await run_in_threadpool(state.start_run, fields, files), status_code=202)

    @app.get("/api/runs/{rid}")
    def run_state(rid: str):
        if not ID.fullmatch(rid) or rid not in state.runs:
            return _error(404, "no such run")
        return state.runs[rid].to_json()

    @app.get("/scenes/{oid}/{name}")
    def scene_file(oid: str, name: str):
        return _file(state, "scenes", oid, name, SCENE_FILES)

    @app.get("/runs/{oid}/{name}")
    def run_file(oid: str, name: str):
        return _file(state, "runs", oid, name, RUN_FILES)

    return app


def _file(state: AppState, kind: str, oid: str, name: str, names: dict):
    path = state.file(kind, oid, name)
    if path is None:
        return _error(404, "not found")
    return FileResponse(path, media_type=names[name], headers={"Cache-Control": "no-store"})


def _warm(state: AppState) -> None:
    try:
        state.worker.call("warm", policy=state.policy)
    except (InputError, WorkerError) as e:  # shown again, with its message, on the first request that needs it
        print(f"moo serve: warming up the simulator failed: {e}", flush=True)
