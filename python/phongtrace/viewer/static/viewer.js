// phongtrace view: the page. It keeps the camera, turns pointer, wheel and touch input into
// camera moves, and asks the server (over one WebSocket) for frames:
// - while the camera moves, at most one preview request per animation frame; the server keeps
//   only the newest one waiting (the preview rendering finishes), so frames never queue;
// - when it stops (250 ms without input) or a control changes, one still request, which the
//   server refines (1, 4, 16... samples per pixel) and which stops anything in flight.
// No build step and no dependencies: plain ES2017 in every current browser.
"use strict";
(() => {
  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const canvas = $("frame");
  const context = canvas.getContext("2d");
  const STILL_AFTER_MS = 250;
  // How often at most the cost panel follows the frames of a moving camera.
  const PANEL_MS = 250;
  const ORBIT_RAD_PER_PX = 0.008;
  const TURN_RAD_PER_S = 0.5;

  // --- 3-vectors ---
  const add = (a, b) => a.map((x, i) => x + b[i]);
  const sub = (a, b) => a.map((x, i) => x - b[i]);
  const mul = (a, s) => a.map((x) => x * s);
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const length = (a) => Math.sqrt(dot(a, a));
  const unit = (a) => mul(a, 1 / (length(a) || 1));
  // Rodrigues: v rotated by angle about the unit axis k.
  const rotate = (v, k, angle) => {
    const c = Math.cos(angle), s = Math.sin(angle);
    return add(add(mul(v, c), mul(cross(k, v), s)), mul(k, dot(k, v) * (1 - c)));
  };

  const state = {
    hello: null, camera: null, start: null, socket: null,
    nextId: 1, drawnId: 0, eventAt: new Map(), scheduled: false, firstEventAt: null,
    header: null, shown: [], frames: 0, stillTimer: null, turning: false, turnAt: 0,
  };

  // --- the camera: orbit about the target, pan in the image plane, zoom toward the target ---
  function orbit(dx, dy) {
    const c = state.camera, up = unit(c.up);
    let offset = rotate(sub(c.eye, c.target), up, -dx * ORBIT_RAD_PER_PX);
    const r = length(offset);
    const elevation = Math.asin(Math.max(-1, Math.min(1, dot(offset, up) / r)));
    const wanted = Math.max(-1.5, Math.min(1.5, elevation + dy * ORBIT_RAD_PER_PX));
    const right = unit(cross(offset, up));
    offset = rotate(offset, right, -(wanted - elevation));
    c.eye = add(c.target, offset);
  }
  function pan(dx, dy) {
    const c = state.camera, forward = unit(sub(c.target, c.eye));
    const right = unit(cross(forward, c.up)), upward = cross(right, forward);
    const perPx = 2 * length(sub(c.eye, c.target)) * Math.tan(c.fov * Math.PI / 360) / canvas.clientHeight;
    const move = add(mul(right, -dx * perPx), mul(upward, dy * perPx));
    c.eye = add(c.eye, move);
    c.target = add(c.target, move);
  }
  function zoom(factor) {
    const c = state.camera, offset = sub(c.eye, c.target);
    c.eye = add(c.target, mul(offset, Math.max(factor, 1e-3 / (length(offset) || 1))));
  }

  // --- what the page asks for ---
  function size() { return $("resolution").value.split("x").map(Number); }
  function params() {
    const c = state.camera, [width, height] = size();
    const p = {
      eye: c.eye, target: c.target, up: c.up, fov: c.fov, width, height,
      spp: Number($("spp").value), max_depth: Number($("max_depth").value),
      shadows: state.hello.lights.map((_, i) => { const box = $(`shadow-${i}`); return box ? box.checked : false; }),
      sampler: $("sampler").value, precision: $("precision").value, layout: $("layout").value,
      bvh: $("bvh").value, output: $("output").value, format: "png",
    };
    const tolerance = $("tolerance").value.trim(), cutoff = $("light_cutoff").value.trim();
    if (tolerance) p.tolerance = Number.isFinite(Number(tolerance)) ? Number(tolerance) : tolerance;
    p.light_cutoff = cutoff === "" ? 0 : (Number.isFinite(Number(cutoff)) ? Number(cutoff) : cutoff);
    if ($("filter").value) p.filter = $("filter").value;
    return p;
  }
  function query(p) {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries(p)) {
      if (k === "format") continue;
      q.set(k, Array.isArray(v) ? v.map((x) => (typeof x === "boolean" ? Number(x) : x)).join(",") : String(v));
    }
    q.set("token", token);
    return q.toString();
  }
  function send(moving) {
    const ws = state.socket;
    if (!ws || ws.readyState !== WebSocket.OPEN) return;
    const id = state.nextId++;
    state.eventAt.set(id, state.firstEventAt || performance.now());
    state.firstEventAt = null;
    ws.send(JSON.stringify({ type: "view", id, moving, preview: Number($("preview").value), params: params() }));
  }
  // A camera event: a preview at the next animation frame (events in between join it), and the
  // still view once input stops. The event's time is kept for the panel's "event to image".
  // The camera's text is updated when a frame is drawn, not per event: each change of the page
  // repaints it, which a browser without a GPU does on the CPU the renderer needs.
  function moved() {
    if (state.firstEventAt === null) state.firstEventAt = performance.now();
    if (!state.scheduled) {
      state.scheduled = true;
      requestAnimationFrame(() => { state.scheduled = false; if (state.firstEventAt !== null) preview(); });
    }
    clearTimeout(state.stillTimer);
    if (!state.turning) state.stillTimer = setTimeout(still, STILL_AFTER_MS);
  }
  // A preview is sent while fewer than two are on their way (one rendering, one waiting): the
  // server keeps only the newest anyway, and the events in between join the next one, sent when
  // a frame arrives.
  let deferred = false;
  function preview() {
    if (state.nextId - 1 - state.drawnId >= 2) { deferred = true; return; }
    deferred = false;
    send(true);
  }
  function still() {
    clearTimeout(state.stillTimer);
    showCamera();
    if (state.firstEventAt === null) state.firstEventAt = performance.now();
    send(false);
  }

  // --- input: pointer (mouse, pen, touch), wheel ---
  const pointers = new Map();
  let gesture = null;
  function pinch() {
    const [a, b] = [...pointers.values()];
    return { distance: Math.hypot(a.x - b.x, a.y - b.y), x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 };
  }
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    gesture = pointers.size === 2 ? pinch() : null;
    e.preventDefault();
  });
  canvas.addEventListener("pointermove", (e) => {
    const last = pointers.get(e.pointerId);
    if (!last || !state.camera) return;
    if (pointers.size === 1) {
      const dx = e.clientX - last.x, dy = e.clientY - last.y;
      if (e.buttons & 2 || e.shiftKey || e.ctrlKey) pan(dx, dy); else orbit(dx, dy);
    }
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (pointers.size === 2 && gesture) {
      const now = pinch();
      zoom(gesture.distance / (now.distance || 1));
      pan(now.x - gesture.x, now.y - gesture.y);
      gesture = now;
    }
    moved();
  });
  const release = (e) => {
    pointers.delete(e.pointerId);
    gesture = pointers.size === 2 ? pinch() : null;
  };
  canvas.addEventListener("pointerup", release);
  canvas.addEventListener("pointercancel", release);
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("wheel", (e) => {
    if (!state.camera) return;
    e.preventDefault();
    zoom(Math.exp(e.deltaY * (e.deltaMode === 1 ? 0.05 : 0.0015)));
    moved();
  }, { passive: false });

  function turn(now) {
    if (!state.turning) return;
    const dt = Math.min(0.1, (now - state.turnAt) / 1000);
    state.turnAt = now;
    orbit(-TURN_RAD_PER_S * dt / ORBIT_RAD_PER_PX, 0);
    moved();
    requestAnimationFrame(turn);
  }
  $("turn").addEventListener("click", () => {
    state.turning = !state.turning;
    $("turn").classList.toggle("on", state.turning);
    if (state.turning) { state.turnAt = performance.now(); requestAnimationFrame(turn); } else still();
  });
  $("reset").addEventListener("click", () => { state.camera = JSON.parse(JSON.stringify(state.start)); showCamera(); still(); });

  // --- frames from the server ---
  function onHeader(header) {
    state.header = header;
  }
  // One image is decoded and drawn at a time; of those that come meanwhile only the newest is
  // kept (on a busy machine the page would otherwise fall behind the server).
  let nextImage = null, drawingNow = false;
  function onImage(data) {
    const header = state.header;
    state.header = null;
    if (!header) return;
    nextImage = { header, data };
    if (!drawingNow) drawNewest();
  }
  async function drawNewest() {
    drawingNow = true;
    while (nextImage) {
      const { header, data } = nextImage;
      nextImage = null;
      await draw(header, data);
    }
    drawingNow = false;
  }
  async function draw(header, data) {
    const bitmap = await createImageBitmap(new Blob([data], { type: header.mime }));
    const [width, height] = size();
    if (canvas.width !== width || canvas.height !== height) { canvas.width = width; canvas.height = height; }
    context.imageSmoothingEnabled = true;
    context.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
    bitmap.close();
    const now = performance.now();
    state.frames += 1;
    state.shown.push(now);
    while (state.shown.length > 2 && now - state.shown[0] > 1000) state.shown.shift();
    const span = state.shown[state.shown.length - 1] - state.shown[0];
    const fps = state.shown.length > 1 && span > 0 ? (state.shown.length - 1) * 1000 / span : 0;
    state.drawnId = Math.max(state.drawnId, header.id);
    if (deferred && state.firstEventAt !== null) preview();
    const sentAt = state.eventAt.get(header.id);
    for (const id of state.eventAt.keys()) if (id <= header.id) state.eventAt.delete(id);
    $("frame").dataset.frames = String(state.frames);
    $("frame").dataset.final = String(header.final);
    // While the camera moves the panel follows at most every PANEL_MS (each repaint costs the
    // renderer CPU on a machine without a GPU); a still view's frames always update it.
    if (header.final || !header.moving || now - panelAt >= PANEL_MS) {
      panelAt = now;
      showCost(header, fps, sentAt === undefined ? null : now - sentAt);
      showCamera();
    }
  }
  let panelAt = -Infinity;

  // --- the panel ---
  const ms = (s) => (s === null || s === undefined ? "" : (1000 * s).toFixed(1) + " ms");
  const count = (n) => (n === null || n === undefined ? "" : Number(n).toLocaleString("en-US"));
  // Text is set only where it changed, and the explain() table rebuilt only when its rows
  // change: the panel is redrawn on every frame, and in a browser without a GPU its layout
  // and paint take CPU time from the renderer on the same cores.
  const put = (id, text) => { const e = $(id); if (e.textContent !== text) e.textContent = text; };
  let explained = "";
  function showCost(h, fps, latency) {
    const s = h.stats;
    put("frame-info", `${h.width}x${h.height}, spp ${h.spp}${h.final ? "" : " (refining)"}`);
    put("fps", fps ? fps.toFixed(1) : "");
    put("latency", latency === null ? "" : latency.toFixed(1) + " ms");
    put("render_ms", ms(s.render_s));
    put("build_ms", ms(s.build_s));
    put("trace_ms", ms(s.trace_s));
    put("shade_ms", ms(s.shade_s));
    put("encode_ms", h.encode_ms.toFixed(1) + " ms");
    for (const k of ["camera_rays", "shadow_rays", "reflection_rays", "samples"]) put(k, count(s[k]));
    put("lights_per_tile", s.lights_per_tile === undefined ? "" : Number(s.lights_per_tile).toFixed(2));
    put("cutoff_bound", s.cutoff_bound === undefined ? "" : Number(s.cutoff_bound).toPrecision(3));
    put("frames", String(state.frames));
    put("cancelled", String(h.cancelled));
    const rows = JSON.stringify(h.explain);
    if (rows !== explained) {
      explained = rows;
      const table = $("explain");
      table.textContent = "";
      for (const [effect, on, why] of h.explain) {
        const row = table.insertRow();
        row.insertCell().textContent = effect;
        const cell = row.insertCell();
        cell.textContent = on ? "on" : "off";
        cell.className = on ? "on" : "off";
        row.insertCell().textContent = why;
      }
    }
    put("error", "");
  }
  function showCamera() {
    const c = state.camera, f = (v) => v.map((x) => x.toPrecision(4)).join(", ");
    $("camera").textContent = `eye ${f(c.eye)} · target ${f(c.target)} · fov ${c.fov.toPrecision(3)}`;
    $("camera").dataset.eye = c.eye.join(",");
  }

  // --- controls, built from the server's hello ---
  function fill(select, values, chosen, label = (v) => v) {
    select.textContent = "";
    for (const v of values) select.add(new Option(label(v), v, false, String(v) === String(chosen)));
  }
  function build(hello) {
    state.hello = hello;
    state.start = hello.camera;
    state.camera = JSON.parse(JSON.stringify(hello.camera));
    $("scene").textContent = hello.scene + (hello.camera_note ? ` (${hello.camera_note})` : "");
    const own = `${hello.camera.width}x${hello.camera.height}`;
    const sizes = ["320x180", "640x360", "960x540", "1280x720", "1920x1080", "3840x2160"];
    fill($("resolution"), sizes.includes(own) ? sizes : [own, ...sizes], own);
    const budgets = [1, 4, 16, 64, 256, 1024].filter((n) => n <= hello.limits.max_spp);
    fill($("spp"), budgets.includes(hello.spp) ? budgets : [...budgets, hello.spp].sort((a, b) => a - b), hello.spp);
    const lights = hello.lights.map((_, i) => `light:${i}`);
    const falseColour = hello.outputs.filter((o) => o !== "color" && !hello.terms.includes(o));
    fill($("output"), ["color", ...hello.terms, ...lights, ...falseColour], "color", (o) => {
      if (o.startsWith("light:")) return `${o} (${hello.lights[Number(o.slice(6))].kind})`;
      return hello.terms.includes(o) ? `${o} term` : o === "color" ? "colour" : `${o} (false colour)`;
    });
    fill($("sampler"), hello.samplers, hello.samplers[0]);
    fill($("precision"), hello.precisions, hello.precisions[0]);
    fill($("layout"), hello.layouts, hello.layouts[0]);
    fill($("bvh"), hello.bvh_presets, hello.bvh);
    $("max_depth").max = String(hello.limits.max_depth);
    $("mirrors").textContent = hello.mirrors ? "" : "no material of this scene reflects (reflectivity 0)";
    $("filter-label").hidden = hello.filters.length === 0;
    for (const f of hello.filters) $("filter").add(new Option(f, f));
    const box = $("shadows");
    for (const [i, light] of hello.lights.entries()) {
      if (light.kind === "ambient") continue;
      const label = document.createElement("label");
      const input = document.createElement("input");
      input.type = "checkbox";
      input.id = `shadow-${i}`;
      input.checked = light.cast_shadows;
      input.addEventListener("change", still);
      label.append(input, ` light ${i} (${light.kind})`);
      box.append(label);
    }
    for (const id of ["resolution", "spp", "output", "max_depth", "sampler", "tolerance", "precision", "layout",
      "bvh", "light_cutoff", "filter"]) $(id).addEventListener("change", still);
    showCamera();
    still();
  }

  function download(path, name) {
    const link = document.createElement("a");
    link.href = `${path}?${query(params())}`;
    link.download = name;
    document.body.append(link);
    link.click();
    link.remove();
  }
  $("save-png").addEventListener("click", () => download("render", "phongtrace.png"));
  $("save-scene").addEventListener("click", () => download("scene.json", "view.json"));

  function connect() {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    const ws = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.binaryType = "arraybuffer";
    state.socket = ws;
    ws.onopen = () => { $("connection").textContent = "connected"; };
    ws.onclose = () => { $("connection").textContent = "disconnected (reload to reconnect)"; };
    ws.onmessage = (event) => {
      if (typeof event.data !== "string") { onImage(event.data); return; }
      const message = JSON.parse(event.data);
      if (message.type === "hello") build(message);
      else if (message.type === "frame") onHeader(message);
      else if (message.type === "error") {
        $("error").textContent = message.message;
        // A refused request gets no frame: it is no longer on its way.
        if (Number.isInteger(message.id)) {
          state.drawnId = Math.max(state.drawnId, message.id);
          if (deferred && state.firstEventAt !== null) preview();
        }
      }
    };
  }
  connect();
})();
