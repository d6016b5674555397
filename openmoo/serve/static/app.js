// The `moo serve` page: plain JS against the app's JSON API (openmoo/serve/app.py).
"use strict";

const $ = (id) => document.getElementById(id);
let options = null;  // GET /api/options
let scene = null;    // the scene shown (POST /api/scene), with the inputs it was made from
let clicks = [];     // [x, y] in the policy's first-frame pixels, one per instruction object

async function api(url, init) {
  const r = await fetch(url, init);
  let body = null;
  try { body = await r.json(); } catch (e) { body = { error: `HTTP ${r.status} ${r.statusText}` }; }
  if (!r.ok) throw new Error((body && (body.error || body.detail)) || `HTTP ${r.status}`);
  return body;
}

function showError(e) { $("error").textContent = e ? String(e.message || e) : ""; }
function modality() { return document.querySelector("input[name=modality]:checked").value; }
function setModality(m) { document.querySelector(`input[name=modality][value=${m}]`).checked = true; updateRows(); }
function verbInfo() { return options.verbs.find((v) => v.verb === $("verb").value); }
function fill(select, values, keep) {
  const old = keep ? select.value : null;
  select.replaceChildren(...values.map((v) => new Option(v, v)));
  if (old && values.includes(old)) select.value = old;
}
function busy(on) { for (const id of ["run", "show", "randomise"]) $(id).disabled = on; }

function fillObjects() {
  const lists = options.objects[$("split").value][$("verb").value];
  fill($("object1"), lists[0], true);
  fill($("object2"), lists[1] || [], true);
  if (lists[1] && $("object2").value === $("object1").value && lists[1].length > 1) {
    $("object2").value = lists[1].find((n) => n !== $("object1").value);
  }
  $("object2-label").hidden = !lists[1];
}

function syncSelects(s) {  // the selects show the scene's split, verb and objects (the typed text stays as typed)
  if (options.splits.includes(s.split)) $("split").value = s.split;
  $("verb").value = s.verb;
  fillObjects();
  s.objects.forEach((name, k) => {
    const sel = $(`object${k + 1}`);
    if ([...sel.options].some((o) => o.value === name)) sel.value = name;
  });
}

function instructionFromSelects() {
  const v = verbInfo();
  $("instruction").value = v.template.replace("{0}", $("object1").value).replace("{1}", $("object2").value);
}

function stale() {
  return !scene || scene.source.instruction !== $("instruction").value || scene.source.seed !== $("seed").value
    || scene.source.variant !== $("variant").value || scene.source.policy !== $("policy").value;
}

async function showScene() {
  showError("");
  const source = { instruction: $("instruction").value, seed: $("seed").value, variant: $("variant").value, policy: $("policy").value };
  $("understood").textContent = "rendering the scene ...";
  busy(true);
  try {
    const s = await api("/api/scene", {
      method: "POST", headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ instruction: source.instruction, seed: source.seed, variant: source.variant, policy: source.policy }),
    });
    scene = { ...s, source };
    clicks = [];
    syncSelects(s);
    $("frame").src = s.image;
    $("understood").textContent = s.understood;
    $("scene-info").textContent = `scene: ${s.instruction} (split ${s.split}, seed ${s.seed}, ${s.variant}); in it: `
      + s.scene_objects.join(", ");
    renderClicks();
    updateRows();
  } catch (e) {
    $("understood").textContent = "";
    showError(e);
  } finally {
    busy(false);
  }
}

async function randomise() {
  showError("");
  try {
    const r = await api(`/api/random?split=${encodeURIComponent($("split").value)}&verb=${encodeURIComponent($("verb").value)}`);
    $("object1").value = r.objects[0];
    if (r.objects[1]) $("object2").value = r.objects[1];
    $("instruction").value = r.instruction;
    $("seed").value = String(r.seed);
    await showScene();
  } catch (e) { showError(e); }
}

function renderClicks() {
  const box = $("dots");
  box.replaceChildren();
  if (!scene) return;
  clicks.forEach(([x, y], k) => {
    const d = document.createElement("span");
    d.className = k === 0 ? "dot" : "dot second";
    d.dataset.object = String(k + 1);
    d.style.left = `${(100 * x) / scene.image_size}%`;
    d.style.top = `${(100 * y) / scene.image_size}%`;
    box.appendChild(d);
  });
  const said = clicks.map(([x, y], k) => `object ${k + 1} (${scene.objects[k]}, dot ${k === 0 ? "1.0" : "0.5"}) at ${x}, ${y}`);
  const next = clicks.length < scene.objects.length ? `click object ${clicks.length + 1}: ${scene.objects[clicks.length]}` : "";
  $("click-help").textContent = [...said, next].filter(Boolean).join(" \u00b7 ");
}

function onFrameClick(ev) {
  if (!scene) return;
  const rect = $("frame").getBoundingClientRect();
  const n = scene.image_size;
  const at = (v, lo, size) => Math.round(Math.min(Math.max(((v - lo) / size) * n, 0), n - 0.1) * 10) / 10;
  if (clicks.length >= scene.objects.length) clicks = [];
  clicks.push([at(ev.clientX, rect.left, rect.width), at(ev.clientY, rect.top, rect.height)]);
  if (modality() !== "click") setModality("click");
  renderClicks();
}

function updateRows() {
  const m = modality();
  const n = scene ? scene.objects.length : verbInfo().objects;
  $("click-row").hidden = m !== "click";
  $("dots").hidden = m !== "click";  // the clicks are what the policy is told only in click mode
  $("image-row").hidden = m !== "image";
  $("image2-label").hidden = n < 2;
}

async function run() {
  showError("");
  const m = modality();
  if (stale()) {  // run what the inputs say: show that scene first (clicks belong to the frame they were made on)
    const hadClicks = m === "click" && scene !== null;
    await showScene();
    if (hadClicks && scene) showError("the scene changed since you clicked: here is the new one; click the objects again");
    if (!scene || m === "click") return;
  }
  const fd = new FormData();
  fd.append("scene", scene.scene);
  fd.append("modality", m);
  fd.append("policy", $("policy").value);
  if (m === "click") fd.append("clicks", clicks.map(([x, y]) => `${x},${y}`).join(";"));
  if (m === "image") {
    for (let k = 1; k <= scene.objects.length; k++) {
      const f = $(`image${k}`).files[0];
      if (f) fd.append(`image${k}`, f, f.name);
    }
  }
  for (const id of ["verdict", "details"]) $(id).replaceChildren();
  $("verdict").className = "";
  $("video").removeAttribute("src");
  $("grounding").removeAttribute("src");
  busy(true);
  try {
    const started = await api("/api/run", { method: "POST", body: fd });
    $("status").textContent = `running ${started.instruction} with ${started.policy} (${m}) ...`;
    await poll(started.run);
  } catch (e) {
    $("status").textContent = "";
    showError(e);
  } finally {
    busy(false);
  }
}

async function poll(id) {
  for (;;) {
    const s = await api(`/api/runs/${id}`);
    if (s.state === "running") {
      $("status").textContent = `running ${s.instruction} with ${s.policy} (${s.modality}): ${s.elapsed} s`;
      await new Promise((ok) => setTimeout(ok, 400));
      continue;
    }
    if (s.state === "error") { $("status").textContent = ""; throw new Error(s.error); }
    const v = s.verdict;
    $("status").textContent = `${s.instruction} with ${s.policy} (${s.modality}), ${s.elapsed} s`;
    $("verdict").textContent = `${v.success ? "SUCCESS" : "FAILURE"} after ${v.steps} steps: ${v.reason}`;
    $("verdict").className = v.success ? "success" : "failure";
    if (s.first_frame) $("grounding").src = s.first_frame;
    if (s.video) $("video").src = s.video;
    const g = s.grounding || {};
    const items = (g.queries || []).map((q) => `told: ${q}`);
    for (const [name, p] of Object.entries(g.clicks || {})) items.push(`click: ${name} at ${p[0]}, ${p[1]} (the mask's dot)`);
    for (const [name, b] of Object.entries(g.detections || {})) items.push(`detected: ${name} ${b ? `box ${b.join(", ")}` : "not found"}`);
    $("details").replaceChildren(...items.map((t) => { const li = document.createElement("li"); li.textContent = t; return li; }));
    return s;
  }
}

async function init() {
  try {
    options = await api("/api/options");
  } catch (e) { showError(e); return; }
  fill($("split"), options.splits);
  $("verb").replaceChildren(...options.verbs.map((v) => new Option(v.template.replace("{0}", "X").replace("{1}", "Y"), v.verb)));
  fill($("variant"), options.variants);
  fill($("policy"), options.policies);
  $("policy").value = options.policy;
  fillObjects();
  instructionFromSelects();
  $("split").addEventListener("change", () => { fillObjects(); instructionFromSelects(); });
  $("verb").addEventListener("change", () => { fillObjects(); instructionFromSelects(); });
  $("object1").addEventListener("change", instructionFromSelects);
  $("object2").addEventListener("change", instructionFromSelects);
  $("randomise").addEventListener("click", randomise);
  $("show").addEventListener("click", showScene);
  $("instruction").addEventListener("keydown", (ev) => { if (ev.key === "Enter") showScene(); });
  $("frame").addEventListener("click", onFrameClick);
  $("clear-clicks").addEventListener("click", () => { clicks = []; renderClicks(); });
  $("run").addEventListener("click", run);
  for (const r of document.querySelectorAll("input[name=modality]")) r.addEventListener("change", updateRows);
  updateRows();
  await showScene();
}

init();
