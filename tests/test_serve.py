"""`moo serve`: the web app through starlette's TestClient (the real app, the real simulator process,
one real episode with the shipped MOO policy): the page, a scene's first frame, a click run with
its verdict and video, one episode at a time (409), uploads and parameters refused with a message,
and no way to reach a file but by a generated id."""

import io
import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

from openmoo.instruction import TEMPLATES
from openmoo.serve import create_app
from openmoo.serve.checks import MAX_BODY_BYTES, MAX_UPLOAD_BYTES

testclient = pytest.importorskip("fastapi.testclient", reason='the web app needs the serve extra: pip install -e ".[serve]"')
pytest.importorskip("python_multipart", reason='the web app needs the serve extra: pip install -e ".[serve]"')

EGGPLANT = (38.0, 56.5)  # the centre of purple eggplant's box in the first frame of "pick purple eggplant", seed 0


@pytest.fixture(scope="module")
def app_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("serve")


@pytest.fixture(scope="module")
def client(app_dir):
    with testclient.TestClient(create_app(workdir=app_dir)) as c:
        yield c


def _scene(client, **body) -> dict:
    r = client.post("/api/scene", json={"instruction": "pick purple eggplant", "seed": 0} | body)
    assert r.status_code == 200, r.text
    return r.json()


def _png(size=(32, 32), colour=(200, 40, 40), fmt="PNG") -> bytes:
    buf = io.BytesIO()
    Image.new("RGB", size, colour).save(buf, format=fmt)
    return buf.getvalue()


def _refused(r, status: int, *words: str) -> str:
    assert r.status_code == status, r.text
    msg = r.json()["error"]
    assert "Traceback" not in msg and all(w in msg for w in words), msg
    return msg


def test_page_and_options(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert '<script src="/static/app.js">' in r.text
    for name, kind in (("app.js", "javascript"), ("app.css", "text/css")):
        r = client.get(f"/static/{name}")
        assert r.status_code == 200 and kind in r.headers["content-type"]
    opts = client.get("/api/options").json()
    assert opts["splits"] == ["train", "unseen_object", "unseen_category"]
    assert [v["template"] for v in opts["verbs"]] == list(TEMPLATES.values())
    assert opts["policy"] == "moo" and "moo" in opts["policies"] and "expert" in opts["policies"]
    assert "purple eggplant" in opts["objects"]["unseen_category"]["pick"][0]
    for split in opts["splits"]:
        for v in opts["verbs"]:
            lists = opts["objects"][split][v["verb"]]
            assert len(lists) == v["objects"] and all(lists), (split, v["verb"])


def test_scene_first_frame(client):
    s = _scene(client)
    assert s["understood"].startswith("understood: pick purple eggplant")
    assert re.fullmatch(r"/scenes/[0-9a-f]{32}/first\.png", s["image"])
    assert s["image_size"] == 128 and s["split"] == "unseen_category" and "purple eggplant" in s["scene_objects"]
    r = client.get(s["image"])
    assert r.status_code == 200 and r.headers["content-type"] == "image/png"
    assert Image.open(io.BytesIO(r.content)).size == (s["frame_size"], s["frame_size"])
    again = _scene(client, verb="pick", objects=["purple eggplant"], instruction=None)  # the same scene, asked by verb + objects
    assert again["scene"] != s["scene"] and client.get(again["image"]).content == r.content  # a seed's first frame is fixed


def test_free_text_is_understood(client):
    s = _scene(client, instruction="could you hand me the purple eggplant please?")
    assert s["understood"].startswith("understood: pick purple eggplant (") and s["instruction"] == "pick purple eggplant"


def test_random_scene(client):
    r = client.get("/api/random", params={"split": "unseen_object", "verb": "move_near"}).json()
    opts = client.get("/api/options").json()["objects"]["unseen_object"]["move_near"]
    assert r["objects"][0] in opts[0] and r["objects"][1] in opts[1] and r["objects"][0] != r["objects"][1]
    assert r["instruction"] == TEMPLATES["move_near"].format(*r["objects"]) and r["seed"] >= 0


def test_click_run_one_at_a_time(client):
    s = _scene(client)
    form = {"scene": s["scene"], "modality": "click", "clicks": f"{EGGPLANT[0]:g},{EGGPLANT[1]:g}"}
    r = client.post("/api/run", data=form)
    assert r.status_code == 202, r.text
    run = r.json()
    assert run["state"] == "running" and re.fullmatch(r"[0-9a-f]{32}", run["run"])
    _refused(client.post("/api/run", data={"scene": s["scene"], "modality": "text"}), 409, "already running", run["run"])
    exemplar = {"image1": ("eggplant.png", _png((24, 20), (120, 40, 160)), "image/png")}  # a good upload: checked, then refused as busy
    _refused(client.post("/api/run", data={"scene": s["scene"], "modality": "image"}, files=exemplar), 409, "already running")
    _refused(client.post("/api/scene", json={"instruction": "pick red soda can"}), 409, "running")
    assert client.get("/api/options").status_code == 200  # the server keeps answering meanwhile
    deadline = time.time() + 240
    while (st := client.get(f"/api/runs/{run['run']}").json())["state"] == "running":
        assert time.time() < deadline, "the episode did not end"
        time.sleep(0.5)
    assert st["state"] == "done", st
    v = st["verdict"]
    assert isinstance(v["success"], bool) and v["steps"] > 0 and v["reason"]
    assert st["grounding"]["clicks"] == {"purple eggplant": list(EGGPLANT)}
    video = client.get(st["video"])
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4" and video.content[4:8] == b"ftyp"
    first = np.asarray(Image.open(io.BytesIO(client.get(st["first_frame"]).content)).convert("RGB"))
    shown = np.asarray(Image.open(io.BytesIO(client.get(s["image"]).content)).convert("RGB"))
    assert first.shape == shown.shape and (first == shown).all(axis=-1).mean() > 0.95  # the frame clicked on, the dot drawn in
    assert client.post("/api/scene", json={"instruction": "pick purple eggplant"}).status_code == 200  # the slot is free again


def _noise_png(side: int) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(np.random.default_rng(0).integers(0, 256, (side, side, 3), dtype=np.uint8)).save(buf, format="PNG")
    return buf.getvalue()


BAD_UPLOADS = {
    "text file": (("notes.txt", b"hello", "text/plain"), 400, ["PNG or JPEG"]),
    "not a png": (("fake.png", b"this is not a png at all", "image/png"), 400, ["not a PNG file"]),
    "jpeg sent as png": (("a.png", _png(fmt="JPEG"), "image/png"), 400, ["not a PNG file"]),
    "too small": (("tiny.png", _png((4, 4)), "image/png"), 400, ["4 x 4 pixels", "8 to 1024"]),
    "too wide": (("wide.png", _png((1500, 20)), "image/png"), 400, ["1500 x 20 pixels"]),
    "truncated": (("cut.png", _noise_png(64)[:300], "image/png"), 400, ["could not be decoded"]),
    "empty": (("empty.png", b"", "image/png"), 400, ["empty"]),
    "over 2 MB": (("big.png", _noise_png(1000), "image/png"), 413, ["2.0 MB"]),
}


@pytest.mark.parametrize("case", list(BAD_UPLOADS))
def test_bad_uploads_refused(client, case):
    upload, status, words = BAD_UPLOADS[case]
    if case == "over 2 MB":
        assert len(upload[1]) > MAX_UPLOAD_BYTES
    s = _scene(client)
    _refused(client.post("/api/run", data={"scene": s["scene"], "modality": "image"}, files={"image1": upload}), status, *words)


def test_upload_limits_and_missing_files(client):
    s = _scene(client)
    _refused(client.post("/api/run", data={"scene": s["scene"], "modality": "image"}), 400, "image1", "one exemplar")
    big = b"x" * (MAX_BODY_BYTES + 1)
    _refused(client.post("/api/run", content=big, headers={"content-type": "multipart/form-data; boundary=b"}), 413, "at most")
    _refused(client.post("/api/run", data={"scene": s["scene"], "modality": "image"},
                         files={"image1": ("a.png", _png(), "image/png"), "image2": ("b.png", _png(), "image/png")}), 400, "image1 only")
    _refused(client.post("/api/run", json={"scene": s["scene"]}), 400, "multipart/form-data")
    r = client.post("/api/run", data={"scene": s["scene"], "modality": "image"}, files={"image1": ("a.png", _png(), "image/png")},
                    headers={"content-type": "multipart/form-data"})  # no boundary
    _refused(r, 400, "form")


@pytest.mark.parametrize("path", [
    "/runs/../../etc/passwd", "/runs/%2e%2e/%2e%2e/etc/passwd", "/runs/%2e%2e%2f%2e%2e%2fetc%2fpasswd/video.mp4",
    "/scenes/..%2F..%2Fpyproject.toml/first.png", "/static/..%2Fapp.py", "/static/%2e%2e%2fapp.py", "/static/app.py",
    "//etc/passwd", "/%2Fetc%2Fpasswd", "/runs/%2Fetc%2Fpasswd/video.mp4", "/runs/" + "0" * 32 + "/video.mp4",
    "/api/runs/..%2F..%2Fetc%2Fpasswd",
])
def test_path_traversal_is_404(client, path):
    r = client.get(path)
    assert r.status_code == 404 and "root:" not in r.text and "[project]" not in r.text


def test_only_generated_names_are_served(client, app_dir):
    s = _scene(client)
    sid = s["scene"]
    (app_dir / "secret.txt").write_text("secret")
    for path in (f"/scenes/{sid}/../../secret.txt", f"/scenes/{sid}/%2e%2e%2f%2e%2e%2fsecret.txt", f"/scenes/{sid}/secret.txt",
                 f"/scenes/{sid.upper()}/first.png", f"/runs/{sid}/first.png"):
        r = client.get(path)
        assert r.status_code == 404 and "secret" not in r.text, path
    assert all(p.parent.parent.name in ("scenes", "runs") or p.name == "secret.txt" for p in app_dir.rglob("*") if p.is_file())


@pytest.mark.parametrize("body,words", [
    ({"seed": -1}, ["seed", "non-negative integer"]),
    ({"seed": "abc"}, ["seed", "'abc'"]),
    ({"seed": 1.5}, ["seed"]),
    ({"seed": True}, ["seed"]),
    ({"variant": "moon"}, ["variant", "'moon'", "table_checker"]),
    ({"instruction": None, "verb": "fly", "objects": ["red soda can"]}, ["verb", "'fly'", "pick"]),
    ({"instruction": None, "verb": "pick", "objects": "red soda can"}, ["objects"]),
    ({"instruction": "pick purple unicorn"}, ["unknown object", "purple unicorn"]),
    ({"instruction": ""}, ["instruction", "empty"]),
    ({"instruction": "sing a song"}, ["instruction", "templates"]),
    ({"distractors": ["purple eggplant"]}, ["distractors", "already in the scene"]),
    ({"distractors": ["purple unicorn"]}, ["distractors", "unknown object"]),
    ({"policy": "../../etc"}, ["policy", "moo"]),
    ({"colour": "red"}, ["unknown field", "colour"]),
])
def test_bad_scene_params_400(client, body, words):
    r = client.post("/api/scene", json={"instruction": "pick purple eggplant", "seed": 0} | body)
    _refused(r, 400, *words)


def test_bad_run_params_400(client):
    s = _scene(client)
    base = {"scene": s["scene"], "modality": "click"}
    cases = [
        ({"scene": "0" * 32}, ["scene", "no such scene"]),
        ({"scene": "../../etc"}, ["scene", "no such scene"]),
        ({"modality": "telepathy"}, ["modality", "'telepathy'", "click"]),
        ({"clicks": "200,10"}, ["clicks", "outside the 128 x 128"]),
        ({"clicks": "10,10;20,20"}, ["clicks", "1 object(s)", "got 2"]),
        ({"clicks": "a,b"}, ["clicks", "'a,b'"]),
        ({"clicks": "-3,5"}, ["clicks", "'-3,5'"]),
        ({"clicks": ""}, ["clicks", "got 0"]),
        ({"clicks": "10,10", "policy": "expert"}, ["expert", "mask"]),
        ({"clicks": "10,10", "policy": "/etc"}, ["policy", "'/etc'"]),
        ({"clicks": "10,10", "colour": "red"}, ["unknown field", "colour"]),
    ]
    for change, words in cases:
        _refused(client.post("/api/run", data=base | change), 400, *words)
    _refused(client.get("/api/random", params={"split": "seen", "verb": "pick"}), 400, "split", "unseen_category")
    _refused(client.get("/api/random", params={"split": "train", "verb": "fly"}), 400, "verb", "place_into")
    _refused(client.post("/api/scene", content=b"{not json", headers={"content-type": "application/json"}), 400, "not JSON")
    _refused(client.get("/api/runs/" + "0" * 32), 404, "no such run")


def test_cli_serve_flags(moo):
    code, err = moo(["serve", "--port", "0"])
    assert code == 2 and "--port" in err and "1 to 65535" not in err  # positive_int: "a whole number >= 1"
    code, err = moo(["serve", "--port", "70000"])
    assert code == 2 and "--port" in err and "1 to 65535" in err


def test_missing_extra_names_the_install(monkeypatch):
    import importlib.util

    from openmoo.serve import _require_extra

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "uvicorn" else real(name, *a))
    with pytest.raises(RuntimeError, match=re.escape('needs uvicorn (not installed): pip install -e ".[serve]"')):
        _require_extra()


def test_import_openmoo_needs_no_web_stack():
    code = "import sys, openmoo, openmoo.serve, openmoo.cli; print(json.dumps(sorted(m for m in ('fastapi', 'uvicorn', 'starlette') if m in sys.modules)))"
    out = subprocess.run([sys.executable, "-c", "import json; " + code], capture_output=True, text=True, check=True).stdout
    assert json.loads(out) == []
