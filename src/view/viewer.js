"use strict";
// Plays trajectory rows back. World frame: x right, y up, angles counter-clockwise (rad); SVG's y points
// down, so every world point is drawn at (x, −y) and every heading as rotate(−θ in degrees).
(function () {
  const D = JSON.parse(document.getElementById("data").textContent);
  const NS = "http://www.w3.org/2000/svg";
  const TRACE_COLOURS = ["#1d3557", "#e76f51", "#2a9d8f", "#9b5de5", "#8d6e00", "#d62828"];
  const WHEEL_COLOURS = ["#e63946", "#f4a261", "#2a9d8f", "#457b9d"];
  const SURFACE_COLOURS = ["#f1e3b1", "#6c757d", "#f77f00", "#ffffff"];
  const SURFACE_NAMES = ["paper", "desk", "edge", "?"];
  // Slip speeds at or below this show as no slip and sit on the chart's floor (m/s).
  const SLIP_FLOOR = 1e-7;
  // Slip at which a patch's ring is fully red (m/s).
  const SLIP_RED = 1e-3;
  const CLOSEUP_HALF_M = 0.07;

  const el = (tag, attrs, parent) => {
    const e = document.createElementNS(NS, tag);
    for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (parent) parent.appendChild(e);
    return e;
  };
  const deg = (r) => (r * 180) / Math.PI;
  const fmt = (v, d) => (v === null || v === undefined || Number.isNaN(v) ? "–" : v.toFixed(d));

  const traces = D.traces;
  const tEnd = Math.max(...traces.map((tr) => tr.t[tr.t.length - 1]));
  const tStart = Math.min(...traces.map((tr) => tr.t[0]));

  // The last row at or before t (the first row before the trace starts).
  function rowAt(tr, t) {
    let lo = 0, hi = tr.t.length - 1;
    if (t <= tr.t[0]) return 0;
    while (lo < hi) {
      const mid = (lo + hi + 1) >> 1;
      if (tr.t[mid] <= t) lo = mid; else hi = mid - 1;
    }
    return lo;
  }

  // ---- the desk scene ----
  const scene = document.getElementById("scene");
  const world = el("g", { id: "world" }, scene);
  const [sw, sh] = D.sheet;
  const halfDiag = 0.5 * Math.hypot(sw, sh);
  let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity;
  for (const tr of traces) {
    for (const [xs, ys] of [[tr.x_p, tr.y_p], [tr.x_p_target, tr.y_p_target], [tr.x_robot, tr.y_robot]]) {
      for (let i = 0; i < xs.length; i++) {
        xmin = Math.min(xmin, xs[i]); xmax = Math.max(xmax, xs[i]);
        ymin = Math.min(ymin, ys[i]); ymax = Math.max(ymax, ys[i]);
      }
    }
  }
  const pad = halfDiag + 0.02;
  const span = Math.max(xmax - xmin, ymax - ymin) + 2 * pad;
  const cx = 0.5 * (xmin + xmax), cy = 0.5 * (ymin + ymax);
  scene.setAttribute("viewBox", `${cx - span / 2} ${-cy - span / 2} ${span} ${span}`);

  const poly = (xs, ys, n) => {
    const pts = [];
    for (let i = 0; i < n; i++) pts.push(`${xs[i]},${-ys[i]}`);
    return pts.join(" ");
  };
  const stroke = (colour, px, extra) =>
    Object.assign({ fill: "none", stroke: colour, "stroke-width": px, "vector-effect": "non-scaling-stroke" }, extra || {});

  const R = D.robot;
  const bodyHalfLength = R.a + 2 * R.patch_half_length;
  const bodyHalfWidth = R.b - 2 * R.patch_half_width;
  const wheelPos = [[R.a, R.b], [R.a, -R.b], [-R.a, R.b], [-R.a, -R.b]];
  const G = traces.map((tr, k) => {
    const colour = TRACE_COLOURS[k % TRACE_COLOURS.length];
    const g = {};
    g.path = el("polyline", stroke(colour, 1, { id: `path-${k}`, "stroke-dasharray": "4 3", opacity: 0.7,
      points: poly(tr.x_p_target, tr.y_p_target, tr.t.length) }), world);
    el("polyline", stroke(colour, 1, { opacity: 0.25, points: poly(tr.x_p, tr.y_p, tr.t.length) }), world);
    g.locus = el("polyline", stroke(colour, 2, { id: `locus-${k}` }), world);
    g.target = el("rect", stroke(colour, 1, { id: `target-${k}`, x: -sw / 2, y: -sh / 2, width: sw, height: sh,
      "stroke-dasharray": "2 3" }), world);
    g.sheet = el("g", { id: `sheet-${k}` }, world);
    el("rect", { x: -sw / 2, y: -sh / 2, width: sw, height: sh, fill: "#fffdf6", "fill-opacity": k === 0 ? 0.95 : 0.5,
      stroke: colour, "stroke-width": 1.5, "vector-effect": "non-scaling-stroke" }, g.sheet);
    // The sheet's x axis, so its heading shows.
    el("line", stroke(colour, 1, { x1: 0, y1: 0, x2: 0.03, y2: 0 }), g.sheet);
    g.robot = el("g", { id: `robot-${k}`, class: "robot" }, world);
    el("rect", { x: -bodyHalfLength, y: -bodyHalfWidth, width: 2 * bodyHalfLength, height: 2 * bodyHalfWidth,
      fill: colour, "fill-opacity": 0.35, stroke: colour, "stroke-width": 1.5, "vector-effect": "non-scaling-stroke" }, g.robot);
    el("line", stroke(colour, 1.5, { x1: 0, y1: 0, x2: R.a, y2: 0 }), g.robot);
    g.wheels = wheelPos.map(([wx, wy], i) => {
      const ring = el("circle", stroke("#000", 2, { id: `slip-${k}-${i + 1}`,
        cx: wx, cy: -wy, r: 2.2 * Math.max(R.patch_half_length, R.patch_half_width) }), g.robot);
      const patch = el("rect", { id: `wheel-${k}-${i + 1}`, x: wx - R.patch_half_length, y: -wy - R.patch_half_width,
        width: 2 * R.patch_half_length, height: 2 * R.patch_half_width, stroke: "#000", "stroke-width": 0.5,
        "vector-effect": "non-scaling-stroke" }, g.robot);
      return { ring, patch };
    });
    g.ll = el("line", stroke("#111", 1.5, { id: `ll-${k}` }), world);
    const markR = 0.6 * R.patch_half_length;
    g.lmin = el("circle", { id: `lmin-${k}`, r: markR, fill: "#0077b6" }, world);
    g.lmid = el("circle", { id: `lmid-${k}`, r: markR, fill: "#111" }, world);
    g.lmax = el("circle", { id: `lmax-${k}`, r: markR, fill: "#d00000" }, world);
    return g;
  });

  const closeup = document.getElementById("closeup");
  el("use", { href: "#world" }, closeup);

  // ---- legend ----
  const legend = document.getElementById("legend");
  const swatch = (colour, text) => {
    const s = document.createElement("span");
    s.innerHTML = `<span class="sw" style="background:${colour}"></span>`;
    s.appendChild(document.createTextNode(text));
    legend.appendChild(s);
  };
  traces.forEach((tr, k) => swatch(TRACE_COLOURS[k % TRACE_COLOURS.length], tr.label));
  SURFACE_NAMES.slice(0, 3).forEach((n, i) => swatch(SURFACE_COLOURS[i], `patch on ${n}`));
  swatch("#d00000", "L_max"); swatch("#111", "L_mid"); swatch("#0077b6", "L_min");
  swatch("#fff", `ring: slip (black none → red ≥ ${SLIP_RED} m/s); dashed: intended path and target sheet`);

  // ---- controls ----
  const slider = document.getElementById("time");
  slider.min = String(tStart);
  slider.max = String(tEnd);
  slider.value = String(tStart);
  const speed = document.getElementById("speed");
  for (const v of [0.25, 0.5, 1, 2, 5, 10, 20, 50]) {
    const o = document.createElement("option");
    o.value = String(v); o.textContent = `${v}×`;
    if (v === 10) o.selected = true;
    speed.appendChild(o);
  }
  const marks = document.getElementById("marks");
  marks.style.height = `${16 * traces.length + 2}px`;
  const frac = (t) => (tEnd > tStart ? (t - tStart) / (tEnd - tStart) : 0);
  traces.forEach((tr, k) => {
    for (const m of tr.marks) {
      const b = document.createElement("button");
      b.type = "button";
      b.className = `mark ${m.kind}`;
      b.dataset.t = String(m.t);
      b.dataset.trace = String(k);
      b.title = `${tr.label}: ${m.text} at ${m.t.toFixed(2)} s`;
      b.style.left = `${100 * frac(m.t)}%`;
      // One row of marks per trajectory, so overlaid runs' marks do not hide each other.
      b.style.top = `${16 * k}px`;
      b.style.zIndex = m.kind === "repetition" ? "1" : "2";
      b.addEventListener("click", () => { pause(); setTime(m.t); });
      marks.appendChild(b);
    }
  });

  // ---- charts ----
  function chart(svg, series, yLabel, toY, yTicks) {
    const W = svg.clientWidth || 900, H = svg.clientHeight || 150;
    const L = 48, Rm = 8, T = 6, B = 18;
    svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
    const ys = yTicks.map((v) => toY(v));
    const lo = Math.min(...ys), hi = Math.max(...ys);
    const px = (t) => L + (W - L - Rm) * frac(t);
    const py = (y) => H - B - ((H - B - T) * (y - lo)) / (hi - lo || 1);
    el("rect", { x: L, y: T, width: W - L - Rm, height: H - B - T, fill: "#fcfcfc", stroke: "#bbb" }, svg);
    for (const v of yTicks) {
      el("line", { x1: L, x2: W - Rm, y1: py(toY(v)), y2: py(toY(v)), stroke: "#eee" }, svg);
      const tx = el("text", { x: L - 4, y: py(toY(v)) + 3, "text-anchor": "end" }, svg);
      tx.textContent = yLabel(v);
    }
    const step = Math.max(1, Math.pow(10, Math.floor(Math.log10(Math.max(tEnd - tStart, 1e-9) / 2))));
    for (let t = Math.ceil(tStart / step) * step; t <= tEnd + 1e-9; t += step) {
      const tx = el("text", { x: px(t), y: H - 4, "text-anchor": "middle" }, svg);
      tx.textContent = `${+t.toFixed(3)} s`;
    }
    for (const s of series) {
      const pts = [];
      for (let i = 0; i < s.t.length; i++) pts.push(`${px(s.t[i]).toFixed(1)},${py(toY(s.y[i])).toFixed(1)}`);
      el("polyline", { points: pts.join(" "), fill: "none", stroke: s.colour, "stroke-width": 1.2,
        "stroke-dasharray": s.dash || "" }, svg);
    }
    const cursor = el("line", { class: "cursor", y1: T, y2: H - B, stroke: "#000", "stroke-width": 1 }, svg);
    svg.addEventListener("click", (ev) => {
      const r = svg.getBoundingClientRect();
      const f = ((ev.clientX - r.left) * (W / r.width) - L) / (W - L - Rm);
      pause();
      setTime(tStart + Math.min(1, Math.max(0, f)) * (tEnd - tStart));
    });
    return (t) => { cursor.setAttribute("x1", px(t)); cursor.setAttribute("x2", px(t)); };
  }
  const DASHES = ["", "5 3", "2 2", "8 3 2 3"];
  const slipSeries = [];
  let slipMax = SLIP_FLOOR * 10;
  traces.forEach((tr, k) => tr.slip.forEach((ys, i) => {
    for (const v of ys) if (v > slipMax) slipMax = v;
    slipSeries.push({ t: tr.t, y: ys, colour: WHEEL_COLOURS[i], dash: DASHES[k % DASHES.length] });
  }));
  const slipTicks = [];
  for (let e = Math.log10(SLIP_FLOOR); e <= Math.ceil(Math.log10(slipMax)); e++) slipTicks.push(Math.pow(10, e));
  const slipCursor = chart(document.getElementById("chart-slip"), slipSeries,
    (v) => v.toExponential(0), (v) => Math.log10(Math.max(v, SLIP_FLOOR)), slipTicks);
  let errMax = 0;
  for (const tr of traces) for (const v of tr.path_error) if (v > errMax) errMax = v;
  const errMm = Math.max(1, errMax * 1000);
  const errStep = Math.pow(10, Math.floor(Math.log10(errMm)));
  const errTicks = [];
  for (let v = 0; v <= Math.ceil(errMm / errStep) * errStep + 1e-9; v += errStep) errTicks.push(v);
  const errCursor = chart(document.getElementById("chart-error"),
    traces.map((tr, k) => ({ t: tr.t, y: tr.path_error.map((v) => 1000 * v), colour: TRACE_COLOURS[k % TRACE_COLOURS.length] })),
    (v) => `${+v.toFixed(3)}`, (v) => v, errTicks);
  // Wheel colours of the slip chart, and which dash is which trajectory.
  WHEEL_COLOURS.forEach((c, i) => swatch(c, `slip, wheel ${i + 1}${i < 2 ? " (hand)" : " (foot)"}`));

  // ---- the state at time t ----
  const readout = document.getElementById("readout");
  const clock = document.getElementById("clock");
  function update(t) {
    const lines = [["", ...traces.map((tr) => tr.label)]];
    const cells = (name, f) => lines.push([name, ...traces.map((tr, k) => f(tr, rowAt(tr, t), k))]);
    traces.forEach((tr, k) => {
      const i = rowAt(tr, t), g = G[k];
      const x = tr.x_robot[i], y = tr.y_robot[i], th = tr.theta_robot[i];
      g.robot.dataset.x = String(x);
      g.robot.dataset.y = String(y);
      g.robot.dataset.theta = String(th);
      g.robot.dataset.row = String(i);
      g.robot.setAttribute("transform", `translate(${x} ${-y}) rotate(${-deg(th)})`);
      g.sheet.setAttribute("transform", `translate(${tr.x_p[i]} ${-tr.y_p[i]}) rotate(${-deg(tr.theta_p[i])})`);
      g.target.setAttribute("transform",
        `translate(${tr.x_p_target[i]} ${-tr.y_p_target[i]}) rotate(${-deg(tr.theta_p_target[i])})`);
      g.locus.setAttribute("points", poly(tr.x_p, tr.y_p, i + 1));
      g.wheels.forEach((w, j) => {
        w.patch.setAttribute("fill", SURFACE_COLOURS[tr.surface[j][i]]);
        w.patch.dataset.surface = SURFACE_NAMES[tr.surface[j][i]];
        const f = Math.min(1, Math.max(0, Math.log10(Math.max(tr.slip[j][i], SLIP_FLOOR) / SLIP_FLOOR) /
          Math.log10(SLIP_RED / SLIP_FLOOR)));
        w.ring.setAttribute("stroke", `rgb(${Math.round(255 * f)},0,0)`);
        w.ring.dataset.slip = String(tr.slip[j][i]);
      });
      const lmax = tr.l_max[i], lmin = tr.l_min[i];
      const vis = lmax !== null && lmin !== null;
      for (const e of [g.ll, g.lmin, g.lmid, g.lmax]) e.setAttribute("visibility", vis ? "visible" : "hidden");
      if (vis) {
        const ux = Math.cos(th), uy = Math.sin(th);
        const at = (s) => [x + s * ux, -(y + s * uy)];
        const [ax, ay] = at(lmax), [bx, by] = at(lmin), [mx, my] = at(0.5 * (lmax + lmin));
        g.ll.setAttribute("x1", ax); g.ll.setAttribute("y1", ay);
        g.ll.setAttribute("x2", bx); g.ll.setAttribute("y2", by);
        g.lmax.setAttribute("cx", ax); g.lmax.setAttribute("cy", ay);
        g.lmin.setAttribute("cx", bx); g.lmin.setAttribute("cy", by);
        g.lmid.setAttribute("cx", mx); g.lmid.setAttribute("cy", my);
      }
    });
    cells("row t (s)", (tr, i) => fmt(tr.t[i], 3));
    cells("s", (tr, i) => fmt(tr.s[i], 4));
    cells("phase", (tr, i) => tr.phase[i]);
    cells("mode", (tr, i) => tr.mode[i]);
    cells("robot x, y (m), θ (°)", (tr, i) => `${fmt(tr.x_robot[i], 4)}, ${fmt(tr.y_robot[i], 4)}, ${fmt(deg(tr.theta_robot[i]), 1)}`);
    cells("sheet x, y (m), θ (°)", (tr, i) => `${fmt(tr.x_p[i], 4)}, ${fmt(tr.y_p[i], 4)}, ${fmt(deg(tr.theta_p[i]), 1)}`);
    cells("path error (mm), (°)", (tr, i) => `${fmt(1000 * tr.path_error[i], 2)}, ${fmt(deg(tr.angle_error[i]), 2)}`);
    cells("LL′ length (mm)", (tr, i) => (tr.l_max[i] === null ? "outside H" : fmt(1000 * (tr.l_min[i] - tr.l_max[i]), 2)));
    for (let j = 0; j < 4; j++) {
      cells(`${j < 2 ? "hand" : "foot"} ${j + 1}: on, slip (m/s)`,
        (tr, i) => `${SURFACE_NAMES[tr.surface[j][i]]}, ${tr.slip[j][i].toExponential(1)}`);
    }
    readout.innerHTML = "";
    lines.forEach((cols, r) => {
      const tr = document.createElement("tr");
      cols.forEach((c) => {
        const td = document.createElement(r === 0 ? "th" : "td");
        td.textContent = c;
        tr.appendChild(td);
      });
      readout.appendChild(tr);
    });
    const x0 = G[0].robot.dataset.x, y0 = G[0].robot.dataset.y;
    closeup.setAttribute("viewBox",
      `${+x0 - CLOSEUP_HALF_M} ${-y0 - CLOSEUP_HALF_M} ${2 * CLOSEUP_HALF_M} ${2 * CLOSEUP_HALF_M}`);
    slipCursor(t);
    errCursor(t);
    clock.textContent = `t = ${t.toFixed(2)} s of ${tEnd.toFixed(2)} s`;
  }

  // The time shown is kept here, not read back from the slider: a range input rounds its value to
  // about 15 digits, which could land just before the row an event mark points at.
  function setTime(t) {
    const tt = Math.min(tEnd, Math.max(tStart, t));
    slider.value = String(tt);
    slider.dataset.time = String(tt);
    update(tt);
  }

  // ---- playback ----
  const playButton = document.getElementById("play");
  let playing = false, last = 0;
  function frame(now) {
    if (!playing) return;
    const t = Math.min(tEnd, +slider.dataset.time + ((now - last) / 1000) * +speed.value);
    last = now;
    setTime(t);
    if (t >= tEnd) pause(); else requestAnimationFrame(frame);
  }
  function pause() { playing = false; playButton.textContent = "Play"; }
  playButton.addEventListener("click", () => {
    if (playing) { pause(); return; }
    if (+slider.dataset.time >= tEnd) setTime(tStart);
    playing = true; playButton.textContent = "Pause"; last = performance.now();
    requestAnimationFrame(frame);
  });
  slider.addEventListener("input", () => { pause(); setTime(+slider.value); });
  setTime(tStart);
  document.body.dataset.ready = "true";
})();
