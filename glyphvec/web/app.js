// glyphvec explore: drag the control points, see the nearest real glyphs.
"use strict";
const $ = (id) => document.getElementById(id);
const NS = "http://www.w3.org/2000/svg";
let state = null;      // {letter, loop_sizes, points: [[x, y], ...] (start, control per curve)}
let original = null;   // the starting glyph, for reset
const history = [];    // undo stack of point lists
let timer = null;

async function api(path, body) {
  const r = await fetch(path, body === undefined ? {} : {
    method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body)});
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
}

function pathD(loopSizes, pts) {
  // each curve: start P_i, control Q_i, end = start of the next curve in its loop
  let d = "", base = 0;
  for (const n of loopSizes) {
    const at = (i) => pts[2 * (base + ((i % n + n) % n))];
    d += `M${at(0)[0]} ${at(0)[1]}`;
    for (let i = 0; i < n; i++) {
      const q = pts[2 * (base + i) + 1], e = at(i + 1);
      d += `Q${q[0]} ${q[1]} ${e[0]} ${e[1]}`;
    }
    d += "Z";
    base += n;
  }
  return d;
}

function draw() {
  const svg = $("canvas");
  svg.innerHTML = "";
  if (!state) return;
  const d = pathD(state.loop_sizes, state.points);
  for (const cls of ["fill", "curve"]) {
    const p = document.createElementNS(NS, "path");
    p.setAttribute("d", d); p.setAttribute("class", cls); p.setAttribute("fill-rule", "nonzero");
    svg.appendChild(p);
  }
  state.points.forEach((pt, i) => {
    const c = document.createElementNS(NS, "circle");
    c.setAttribute("cx", pt[0]); c.setAttribute("cy", pt[1]); c.setAttribute("r", 0.009);
    c.setAttribute("class", i % 2 ? "ctl" : "on");
    c.dataset.index = i;
    c.addEventListener("pointerdown", startDrag);
    svg.appendChild(c);
  });
}

function startDrag(ev) {
  const i = +ev.target.dataset.index, svg = $("canvas");
  history.push(state.points.map((p) => p.slice()));
  svg.setPointerCapture(ev.pointerId);
  const move = (e) => {
    const r = svg.getBoundingClientRect();
    state.points[i] = [Math.min(Math.max((e.clientX - r.left) / r.width, 0), 1),
                       Math.min(Math.max((e.clientY - r.top) / r.height, 0), 1)];
    draw(); schedule();
  };
  const up = () => { svg.removeEventListener("pointermove", move);
                     svg.removeEventListener("pointerup", up); };
  svg.addEventListener("pointermove", move);
  svg.addEventListener("pointerup", up);
}

function schedule() { clearTimeout(timer); timer = setTimeout(query, 150); }

async function query() {
  if (!state) return;
  try {
    const r = await api("/api/neighbors", {letter: state.letter, points: state.points, k: 7});
    const ol = $("neighbors"); ol.innerHTML = "";
    for (const n of r.neighbors) {
      const li = document.createElement("li");
      li.dataset.row = n.row;
      li.innerHTML = `<svg width="64" height="64" viewBox="0 0 1 1"><path fill="#333" ` +
        `d="${pathD(n.loop_sizes, n.points)}"/></svg><span><b>${esc(n.family)}</b> ` +
        `${esc(n.style)}<br><small>${n.distance.toFixed(4)}</small></span>`;
      li.addEventListener("click", () => begin(n));
      ol.appendChild(li);
    }
    $("status").textContent = `${r.neighbors.length} neighbours`;
  } catch (e) { $("status").textContent = e.message; }
}

function esc(s) { return String(s).replace(/[&<>"]/g, (c) => `&#${c.charCodeAt(0)};`); }

function begin(g) {
  state = {letter: g.letter || g.character, loop_sizes: g.loop_sizes,
           points: g.points.map((p) => p.slice())};
  original = state.points.map((p) => p.slice());
  history.length = 0;
  draw(); query();
}

async function loadLetter() {
  const r = await api(`/api/glyphs?letter=${encodeURIComponent($("letter").value)}`);
  const sel = $("start"); sel.innerHTML = "";
  for (const g of r.glyphs) {
    const o = document.createElement("option");
    o.value = g.row; o.textContent = `${g.family} ${g.style}`; sel.appendChild(o);
  }
  if (r.glyphs.length) begin(await api("/api/start", {row: r.glyphs[0].row}));
}

$("start").addEventListener("change", async () =>
  begin(await api("/api/start", {row: +$("start").value})));
$("letter").addEventListener("change", loadLetter);
$("undo").addEventListener("click", () => {
  if (history.length) { state.points = history.pop(); draw(); query(); } });
$("reset").addEventListener("click", () => {
  if (original) { history.push(state.points); state.points = original.map((p) => p.slice());
                  draw(); query(); } });
$("download").addEventListener("click", () => {
  if (!state) return;
  const svg = `<svg xmlns="${NS}" viewBox="0 0 1 1" width="512" height="512">` +
    `<path fill-rule="nonzero" d="${pathD(state.loop_sizes, state.points)}"/></svg>\n`;
  const a = document.createElement("a");
  a.href = URL.createObjectURL(new Blob([svg], {type: "image/svg+xml"}));
  a.download = `glyphvec-${state.letter}.svg`; a.click();
});
$("upload").addEventListener("change", async (ev) => {
  const f = ev.target.files[0]; if (!f) return;
  // base64 through a data: URL: spreading the bytes into String.fromCharCode overflows the
  // argument limit of some browsers on images of ~100 KB and more
  if (f.size > 3 * 1024 * 1024) {  // base64 grows it by 4/3; the server takes 4 MiB bodies
    $("status").textContent = `${f.name}: larger than 3 MiB, not sent`; return;
  }
  const b64 = await new Promise((ok, bad) => {
    const r = new FileReader();
    r.onload = () => ok(String(r.result).split(",", 2)[1] || "");
    r.onerror = () => bad(r.error); r.readAsDataURL(f);
  });
  try { begin(await api("/api/upload", {image: b64})); }
  catch (e) {
    if (!/not recognised/.test(e.message)) { $("status").textContent = e.message; return; }
    // the classifier is not sure of the letter: the letter chosen on the page decides
    try { begin(await api("/api/upload", {image: b64, letter: $("letter").value})); }
    catch (e2) { $("status").textContent = e2.message; }
  }
});

(async () => {
  const r = await api("/api/letters");
  for (const l of r.letters) {
    const o = document.createElement("option"); o.value = o.textContent = l;
    $("letter").appendChild(o);
  }
  await loadLetter();
})();
