// The page of `spinup serve`: every change goes to the server, which writes the project folder and
// runs the engine; the page keeps nothing the server does not also have.
"use strict";
const $ = (id) => document.getElementById(id);
const SVG = "http://www.w3.org/2000/svg";
const state = {char: null, W: 0, H: 0, skeleton: [], mode: "joints", busy: false};

async function api(path, opts = {}) {
  opts.headers = Object.assign({"X-Spinup": "1"}, opts.headers || {});
  const r = await fetch(path, opts);
  const body = r.headers.get("content-type")?.includes("json") ? await r.json() : await r.blob();
  if (!r.ok) throw new Error(body.error || `HTTP ${r.status}`);
  return body;
}

function say(id, text, error = false) {
  $(id).textContent = text;
  $(id).classList.toggle("error", error);
}

// -- build events: one table row per task, a bar for tasks that report progress ------------------
function follow(buildId, onDone) {
  return new Promise((resolve) => {
    const es = new EventSource(`/api/builds/${buildId}/events`);
    es.onmessage = (m) => {
      const ev = JSON.parse(m.data);
      if (ev.event === "clip") addClip(ev);
      else if (ev.event === "done") { es.close(); onDone && onDone(ev); resolve(ev); }
      else if (ev.task) taskRow(ev);
    };
    es.onerror = () => { es.close(); resolve({error: "lost the connection to the server"}); };
  });
}

function taskRow(ev) {
  const id = `task-${ev.task}-${ev.target}`.replace(/[^A-Za-z0-9_-]/g, "_");
  let tr = document.getElementById(id);
  if (!tr) {
    tr = document.createElement("tr");
    tr.id = id;
    tr.dataset.task = ev.task;
    tr.dataset.target = ev.target;
    tr.innerHTML = "<td></td><td></td><td></td><td><progress max='1' value='0' hidden></progress></td><td></td>";
    tr.children[0].textContent = ev.task;
    tr.children[1].textContent = ev.target;
    $("tasks").tBodies[0].appendChild(tr);
  }
  const bar = tr.querySelector("progress");
  if (ev.event === "progress") {
    bar.hidden = false; bar.max = ev.total || 1; bar.value = ev.done || 0;
    return;
  }
  if (ev.event === "warning" || ev.event === "notice") return;
  tr.className = ev.event;
  tr.dataset.status = ev.event;
  tr.children[2].textContent = ev.event === "start" ? "running" : ev.event;
  if (ev.event === "ran" || ev.event === "cached") { bar.value = bar.max; }
  if (ev.event === "ran" || ev.event === "failed") tr.children[4].textContent = ev.seconds.toFixed(1);
  if (ev.event === "failed") tr.title = ev.error || "";
}

// -- step 1: upload -----------------------------------------------------------------------------
$("drawing-file").addEventListener("change", async (e) => {
  const file = e.target.files[0];
  if (!file) return;
  say("upload-status", `uploading ${file.name} and running prepare ...`);
  try {
    const r = await api(`/api/drawings?filename=${encodeURIComponent(file.name)}`, {method: "POST", body: file});
    const done = await follow(r.build);
    if (done.error) return say("upload-status", done.error, true);
    await refreshState(r.character);
    say("upload-status", `${r.character}: prepared in ${done.seconds} s`);
  } catch (err) { say("upload-status", err.message, true); }
  e.target.value = "";
});

$("character").addEventListener("change", (e) => openCharacter(e.target.value));

async function refreshState(select) {
  const s = await api("/api/state");
  $("preset").textContent = `preset: ${s.preset}`;
  $("project").textContent = `project: ${s.project}`;
  const sel = $("character");
  sel.innerHTML = "";
  for (const c of s.characters) sel.add(new Option(c.name, c.name));
  fillChoices("motions", s.motions, s.chosen.motions.length ? s.chosen.motions : [s.motions.includes("dab") ? "dab" : s.motions[0]]);
  fillChoices("cameras", s.cameras, s.chosen.cameras);
  $("template").innerHTML = "";
  for (const t of s.templates) $("template").add(new Option(t.replace("_", " "), t));
  const name = select || (s.characters.length ? s.characters[s.characters.length - 1].name : null);
  if (name) { sel.value = name; await openCharacter(name); }
  if (name && s.report) showViewer();
}

function fillChoices(id, names, chosen) {
  const box = $(id);
  const was = new Set([...box.querySelectorAll("input:checked")].map((i) => i.value));
  box.innerHTML = "";
  for (const n of names) {
    const l = document.createElement("label");
    l.innerHTML = `<input type="checkbox" name="${id}">`;
    const input = l.firstChild;
    input.value = n;
    input.checked = was.size ? was.has(n) : chosen.includes(n);
    l.append(" " + n);
    box.appendChild(l);
  }
}

// -- step 2: the mask brush and the joints ------------------------------------------------------
async function openCharacter(name) {
  state.char = name;
  const t = Date.now();
  $("overlay").src = `/files/${name}/prepare/overlay.png?t=${t}`;
  const img = $("drawing");
  await new Promise((ok, bad) => { img.onload = ok; img.onerror = bad; img.src = `/api/characters/${name}/drawing?t=${t}`; });
  $("drawing-small").src = img.src;
  state.W = img.naturalWidth; state.H = img.naturalHeight;
  await loadMask(name);
  await loadJoints(name);
  for (const id of ["step-check", "step-animate"]) $(id).hidden = false;
}

async function loadMask(name) {
  const blob = await api(`/api/characters/${name}/mask?t=${Date.now()}`);
  const bmp = await createImageBitmap(blob);
  const cv = $("mask");
  cv.width = state.W; cv.height = state.H;
  const ctx = cv.getContext("2d");
  ctx.drawImage(bmp, 0, 0);
  const px = ctx.getImageData(0, 0, cv.width, cv.height);
  for (let i = 0; i < px.data.length; i += 4) {
    const on = px.data[i] > 127;
    px.data[i] = 255; px.data[i + 1] = 0; px.data[i + 2] = 110; px.data[i + 3] = on ? 255 : 0;
  }
  ctx.putImageData(px, 0, 0);
}

function setMode(mode) {
  state.mode = mode;
  $("stage").className = `stage mode-${mode}`;
  for (const b of document.querySelectorAll(".tools button[data-mode]")) b.classList.toggle("on", b.dataset.mode === mode);
}
for (const b of document.querySelectorAll(".tools button[data-mode]")) b.addEventListener("click", () => setMode(b.dataset.mode));

function paint(e) {
  const cv = $("mask");
  const k = cv.width / cv.clientWidth;
  const ctx = cv.getContext("2d");
  ctx.globalCompositeOperation = state.mode === "erase" ? "destination-out" : "source-over";
  ctx.fillStyle = "rgb(255,0,110)";
  ctx.beginPath();
  ctx.arc(e.offsetX * k, e.offsetY * k, $("brush").value * k, 0, 2 * Math.PI);
  ctx.fill();
}
$("mask").addEventListener("pointerdown", (e) => { $("mask").setPointerCapture(e.pointerId); paint(e); });
$("mask").addEventListener("pointermove", (e) => { if (e.buttons) paint(e); });

$("save-mask").addEventListener("click", async () => {
  say("edit-status", "saving the mask and running prepare ...");
  const blob = await new Promise((ok) => $("mask").toBlob(ok, "image/png"));
  await saved(api(`/api/characters/${state.char}/mask`, {method: "POST", body: blob}), "mask");
});

async function loadJoints(name) {
  const doc = await api(`/api/characters/${name}/joints?t=${Date.now()}`);
  state.skeleton = doc.skeleton;
  $("template").value = doc.template in {biped: 1, quadruped: 1, six_arms: 1} ? doc.template : "biped";
  drawJoints();
}

function drawJoints() {
  const svg = $("joints");
  svg.setAttribute("viewBox", `0 0 ${state.W} ${state.H}`);
  svg.setAttribute("preserveAspectRatio", "none");
  svg.innerHTML = "";
  const at = Object.fromEntries(state.skeleton.map((j) => [j.name, j]));
  for (const j of state.skeleton) {
    if (!j.parent || !at[j.parent]) continue;
    const l = document.createElementNS(SVG, "line");
    l.dataset.child = j.name;
    svg.appendChild(l);
  }
  const r = Math.max(state.W, state.H) / 80;
  for (const j of state.skeleton) {
    const c = document.createElementNS(SVG, "circle");
    c.dataset.name = j.name;
    c.setAttribute("r", r);
    const title = document.createElementNS(SVG, "title");
    title.textContent = j.name;
    c.appendChild(title);
    c.addEventListener("pointerdown", (e) => { c.setPointerCapture(e.pointerId); c.dragging = true; });
    c.addEventListener("pointerup", () => { c.dragging = false; });
    c.addEventListener("pointermove", (e) => {
      if (!c.dragging) return;
      const p = svg.createSVGPoint();
      p.x = e.clientX; p.y = e.clientY;
      const q = p.matrixTransform(svg.getScreenCTM().inverse());
      j.loc = [Math.min(Math.max(q.x, 0), state.W - 1), Math.min(Math.max(q.y, 0), state.H - 1)];
      c.classList.add("moved");
      placeJoints();
    });
    svg.appendChild(c);
  }
  placeJoints();
}

function placeJoints() {
  const at = Object.fromEntries(state.skeleton.map((j) => [j.name, j]));
  for (const c of $("joints").querySelectorAll("circle")) {
    const j = at[c.dataset.name];
    c.setAttribute("cx", j.loc[0]); c.setAttribute("cy", j.loc[1]);
  }
  for (const l of $("joints").querySelectorAll("line")) {
    const j = at[l.dataset.child], p = at[j.parent];
    l.setAttribute("x1", p.loc[0]); l.setAttribute("y1", p.loc[1]);
    l.setAttribute("x2", j.loc[0]); l.setAttribute("y2", j.loc[1]);
  }
}

$("save-joints").addEventListener("click", async () => {
  say("edit-status", "saving the joints (char_cfg.yaml) and running prepare ...");
  await saved(api(`/api/characters/${state.char}/joints`, {method: "POST", headers: {"Content-Type": "application/json"},
    body: JSON.stringify({skeleton: state.skeleton})}), "joints");
});

$("use-template").addEventListener("click", async () => {
  const t = $("template").value;
  say("edit-status", `placing the ${t} joint tree and running prepare ...`);
  await saved(api(`/api/characters/${state.char}/joints`, {method: "POST", headers: {"Content-Type": "application/json"},
    body: JSON.stringify({template: t})}), `${t} joints`);
});

async function saved(request, what) {
  try {
    const r = await request;
    const done = await follow(r.build);
    if (done.error) return say("edit-status", done.error, true);
    await openCharacter(state.char);
    say("edit-status", `${what} saved; prepare ${done.ran.length ? "re-ran" : "was cached"} (${done.seconds} s)`);
  } catch (err) { say("edit-status", err.message, true); }
}

// -- step 3: animate ----------------------------------------------------------------------------
$("bvh-file").addEventListener("change", async (e) => {
  const file = e.target.files[0];
  if (!file) return;
  try {
    const r = await api(`/api/motions?filename=${encodeURIComponent(file.name)}`, {method: "POST", body: file});
    await refreshState(state.char);
    const box = [...$("motions").querySelectorAll("input")].find((i) => i.value === r.motion);
    if (box) box.checked = true;
  } catch (err) { say("summary", err.message, true); }
  e.target.value = "";
});

$("animate").addEventListener("click", async () => {
  const pick = (id) => [...$(id).querySelectorAll("input:checked")].map((i) => i.value);
  $("animate").disabled = true;
  $("tasks").tBodies[0].innerHTML = "";
  $("clips").innerHTML = "";
  say("summary", "building ...");
  $("summary").dataset.state = "running";
  try {
    const r = await api("/api/animate", {method: "POST", headers: {"Content-Type": "application/json"},
      body: JSON.stringify({character: state.char, motions: pick("motions"), cameras: pick("cameras")})});
    $("step-results").hidden = false;
    const done = await follow(r.build);
    $("summary").dataset.state = done.error ? "failed" : done.ran.length ? "ran" : "cached";
    $("summary").dataset.ran = JSON.stringify(done.ran || []);
    if (done.error) say("summary", done.error, true);
    else if (!done.ran.length) say("summary", `cached: all ${done.total} tasks were up to date (${done.seconds} s)`);
    else say("summary", `re-ran ${done.ran.length} of ${done.total} tasks (${done.seconds} s): ${done.ran.join(", ")}; `
                        + `${done.cached} cached`);
    if (!done.error) showViewer();
  } catch (err) { say("summary", err.message, true); $("summary").dataset.state = "failed"; }
  $("animate").disabled = false;
});

function showViewer() {
  const frame = $("report-frame");
  frame.src = `/files/report/index.html?t=${Date.now()}#viewer-${state.char}`;
  frame.hidden = false;
  $("step-results").hidden = false;
}

// -- step 4: results ----------------------------------------------------------------------------
function addClip(ev) {
  $("step-results").hidden = false;
  const id = `clip-${ev.target}`.replace(/[^A-Za-z0-9_-]/g, "_");
  document.getElementById(id)?.remove();
  const fig = document.createElement("figure");
  fig.className = "clip";
  fig.id = id;
  fig.dataset.target = ev.target;
  const t = Date.now();
  const src = ev.files.mp4 || ev.files.gif;
  const media = ev.files.mp4 ? `<video src="/files/${src}?t=${t}" autoplay loop muted playsinline></video>`
                             : `<img src="/files/${src}?t=${t}" alt="clip">`;
  fig.innerHTML = `<figcaption></figcaption>${media}<div>`
    + (ev.files.gif ? `<a href="/files/${ev.files.gif}?download=1">GIF</a>` : "")
    + (ev.files.mp4 ? `<a href="/files/${ev.files.mp4}?download=1">MP4</a>` : "")
    + `<a href="/files/${ev.glb}?download=1">GLB</a><a href="/files/${ev.fbx}?download=1">FBX</a></div>`;
  fig.querySelector("figcaption").textContent = ev.target;
  $("clips").appendChild(fig);
}

refreshState().catch((err) => say("upload-status", err.message, true));
