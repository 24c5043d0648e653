// hertzfix plan page: builds the 3-D view, the table interaction, load cases and convergence
// from the JSON in #hertzfix-data (lengths in mm). Geometry is computed in Python
// (hertzfix.html); this script only draws it.
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("hertzfix-data").textContent);
  var scene = data.scene;
  var view = document.getElementById("view");
  var PART = "#b9c3cf", SELECT = "#ff2e88", LIFTED = "#c8ccd2";
  var CAMERA = { eye: { x: 1.45, y: -1.55, z: 1.05 }, up: { x: 0, y: 0, z: 1 },
                 center: { x: 0, y: 0, z: 0 } };

  // base64 -> typed array (the page's platform is little-endian, as the data are)
  function decode(b64, Type) {
    var bin = atob(b64), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) { bytes[i] = bin.charCodeAt(i); }
    return new Type(bytes.buffer);
  }
  // interleaved (n*3) -> three arrays
  function split(flat, Type) {
    var n = flat.length / 3, a = new Type(n), b = new Type(n), c = new Type(n);
    for (var i = 0; i < n; i++) { a[i] = flat[3 * i]; b[i] = flat[3 * i + 1]; c[i] = flat[3 * i + 2]; }
    return [a, b, c];
  }
  function meshTrace(m, colour, opacity, hover, name) {
    var x = [], y = [], z = [], i = [], j = [], k = [];
    m.vertices.forEach(function (v) { x.push(v[0]); y.push(v[1]); z.push(v[2]); });
    m.faces.forEach(function (f) { i.push(f[0]); j.push(f[1]); k.push(f[2]); });
    return { type: "mesh3d", name: name, x: x, y: y, z: z, i: i, j: j, k: k, color: colour,
             opacity: opacity, flatshading: false, showlegend: false,
             lighting: { ambient: 0.55, diffuse: 0.7, specular: 0.15 },
             hovertemplate: hover + "<extra></extra>" };
  }
  function line(a, b, colour, width, dash, hover, name) {
    return { type: "scatter3d", mode: "lines", name: name, x: [a[0], b[0]], y: [a[1], b[1]],
             z: [a[2], b[2]], line: { color: colour, width: width, dash: dash },
             showlegend: false, hovertemplate: hover + "<extra></extra>" };
  }

  var traces = [], partIndex = -1, restIndex = -1, base = null;
  if (scene.part) {
    base = decode(scene.part.vertices, Float32Array);
    var xyz = split(base, Float32Array);
    var ijk = split(decode(scene.part.faces, Uint32Array), Int32Array);
    var part = { type: "mesh3d", name: "part", x: xyz[0], y: xyz[1], z: xyz[2],
                 i: ijk[0], j: ijk[1], k: ijk[2], color: PART, opacity: 0.55, flatshading: true,
                 lighting: { ambient: 0.5, diffuse: 0.75, specular: 0.1, roughness: 0.8 },
                 lightposition: { x: 2000, y: -3000, z: 4000 }, hoverinfo: "skip",
                 showlegend: false };
    if (data.loads.length) {
      restIndex = traces.length;
      traces.push(Object.assign({}, part, { name: "part at rest", opacity: 0.12, visible: false }));
    }
    partIndex = traces.length;
    traces.push(part);
  }
  var perContact = [], owner = {};   // owner: trace index -> contact of a tip, arrow or normal
  scene.contacts.forEach(function (c, i) {
    var idx = {};
    if (c.sphere) { idx.sphere = traces.length; traces.push(meshTrace(c.sphere, c.colour, 0.85, c.hover, "tip " + i)); }
    idx.shaft = traces.length;
    traces.push(line(c.arrow_tail, c.arrow_head, c.colour, 7, "solid", c.hover, "preload " + i));
    if (c.cone) { idx.cone = traces.length; traces.push(meshTrace(c.cone, c.colour, 1.0, c.hover, "arrow " + i)); }
    idx.normal = traces.length;
    traces.push(line(c.point, c.normal_end, "#30343b", 3, "dash", c.hover, "normal " + i));
    perContact.push(idx);
    Object.keys(idx).forEach(function (key) { owner[idx[key]] = i; });
  });
  var pts = scene.contacts.map(function (c) { return c.point; });
  var markerIndex = traces.length;
  traces.push({ type: "scatter3d", mode: "markers", name: "contacts",
                x: pts.map(function (p) { return p[0]; }), y: pts.map(function (p) { return p[1]; }),
                z: pts.map(function (p) { return p[2]; }),
                marker: { size: 4, color: scene.contacts.map(function (c) { return c.colour; }),
                          line: { color: "#111", width: 1 } },
                hovertemplate: scene.contacts.map(function (c) { return c.hover + "<extra></extra>"; }),
                showlegend: false });
  // contact numbers at the arrow tails, outside the tips
  var labelIndex = traces.length;
  traces.push({ type: "scatter3d", mode: "text", name: "numbers",
                x: scene.contacts.map(function (c) { return c.label[0]; }),
                y: scene.contacts.map(function (c) { return c.label[1]; }),
                z: scene.contacts.map(function (c) { return c.label[2]; }),
                text: scene.contacts.map(function (c, i) { return "<b>" + i + "</b>"; }),
                textposition: "middle center", textfont: { size: 15, color: "#111" },
                hovertemplate: scene.contacts.map(function (c) { return c.hover + "<extra></extra>"; }),
                showlegend: false });
  // the stress-ratio legend: a colour bar carried by an invisible one-point trace
  traces.push({ type: "scatter3d", mode: "markers", x: [pts[0][0]], y: [pts[0][1]], z: [pts[0][2]],
                marker: { size: 0.1, opacity: 0, color: [0], cmin: 0, cmax: 1,
                          colorscale: scene.ratio_stops, showscale: true,
                          colorbar: { title: { text: "stress ratio<br><sub>red: > 1, grey: n/a</sub>" },
                                      len: 0.6, thickness: 14, x: 1.0 } },
                hoverinfo: "skip", showlegend: false });
  var selIndex = traces.length;
  traces.push({ type: "scatter3d", mode: "markers", name: "selected", x: [null], y: [null], z: [null],
                marker: { size: 22, symbol: "circle-open", color: SELECT, line: { width: 4, color: SELECT } },
                hoverinfo: "skip", showlegend: false, visible: false });

  function axis(t) { return { title: { text: t }, backgroundcolor: "#fbfcfd", gridcolor: "#e3e7ec" }; }
  var layout = { margin: { l: 0, r: 0, t: 0, b: 0 }, paper_bgcolor: "#fff", showlegend: false,
                 scene: { aspectmode: "data", camera: JSON.parse(JSON.stringify(CAMERA)),
                          xaxis: axis("x (mm)"), yaxis: axis("y (mm)"), zaxis: axis("z (mm)") },
                 hoverlabel: { align: "left" } };
  var config = { displaylogo: false, responsive: true };

  var rows = Array.prototype.slice.call(document.querySelectorAll("[data-contact]"));
  var details = document.getElementById("details");
  var selected = -1, lifted = [];

  function tipOpacity(i) {
    if (lifted.indexOf(i) >= 0) { return 0.25; }
    return selected < 0 || selected === i ? 0.85 : 0.3;
  }
  function select(i) {
    selected = selected === i ? -1 : i;
    rows.forEach(function (r) { r.classList.toggle("selected", Number(r.dataset.contact) === selected); });
    var spheres = [], opac = [];
    perContact.forEach(function (idx, k) { if (idx.sphere !== undefined) { spheres.push(idx.sphere); opac.push(tipOpacity(k)); } });
    var p = selected >= 0 ? pts[selected] : [null, null, null];
    var jobs = [];
    if (spheres.length) { jobs.push(Plotly.restyle(view, { opacity: opac }, spheres)); }
    jobs.push(Plotly.restyle(view, { x: [[p[0]]], y: [[p[1]]], z: [[p[2]]], visible: selected >= 0 }, [selIndex]));
    details.innerHTML = selected >= 0 ? scene.contacts[selected].hover : "";
    if (selected >= 0) { rows[selected].scrollIntoView({ block: "nearest", inline: "nearest" }); }
    return Promise.all(jobs);
  }
  rows.forEach(function (r) {
    r.addEventListener("click", function () { select(Number(r.dataset.contact)); });
    r.addEventListener("keydown", function (e) { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); select(Number(r.dataset.contact)); } });
  });

  function showCase(k) {
    var info = document.getElementById("load-info");
    var cells = document.querySelectorAll(".load-force");
    var c = null;
    data.loads.forEach(function (x) { if (x.index === k) { c = x; } });
    lifted = c ? c.lifted_off : [];
    var pick = document.getElementById("load-select");
    if (pick) { pick.value = String(c ? k : -1); }
    rows.forEach(function (r, i) { r.classList.toggle("lifted", lifted.indexOf(i) >= 0); });
    Array.prototype.forEach.call(cells, function (cell, i) {
      cell.textContent = c && c.forces && c.forces[i] !== null ? c.forces[i].toPrecision(4) : "–";
    });
    var jobs = [];
    if (partIndex >= 0) {
      var n = base.length / 3, x = new Float32Array(n), y = new Float32Array(n), z = new Float32Array(n);
      var R = c ? c.R : [[1, 0, 0], [0, 1, 0], [0, 0, 1]], t = c ? c.t : [0, 0, 0];
      for (var i = 0; i < n; i++) {
        var a = base[3 * i], b = base[3 * i + 1], d = base[3 * i + 2];
        x[i] = R[0][0] * a + R[0][1] * b + R[0][2] * d + t[0];
        y[i] = R[1][0] * a + R[1][1] * b + R[1][2] * d + t[1];
        z[i] = R[2][0] * a + R[2][1] * b + R[2][2] * d + t[2];
      }
      jobs.push(Plotly.restyle(view, { x: [x], y: [y], z: [z] }, [partIndex]));
      jobs.push(Plotly.restyle(view, { visible: !!c }, [restIndex]));
    }
    var spheres = [], colours = [], opac = [];
    perContact.forEach(function (idx, i) {
      if (idx.sphere !== undefined) {
        spheres.push(idx.sphere); opac.push(tipOpacity(i));
        colours.push(lifted.indexOf(i) >= 0 ? LIFTED : scene.contacts[i].colour);
      }
    });
    if (spheres.length) { jobs.push(Plotly.restyle(view, { color: colours, opacity: opac }, spheres)); }
    info.textContent = c ? c.name + ": " + c.text + "." : "As preloaded, no external load.";
    return Promise.all(jobs);
  }

  var ready = [Plotly.newPlot(view, traces, layout, config).then(function () {
    view.on("plotly_click", function (ev) {
      var p = ev && ev.points && ev.points[0];
      if (!p) { return; }
      if (p.curveNumber === markerIndex || p.curveNumber === labelIndex) { select(p.pointNumber); }
      else if (owner[p.curveNumber] !== undefined) { select(owner[p.curveNumber]); }
    });
    document.getElementById("reset-view").addEventListener("click", function () {
      Plotly.relayout(view, { "scene.camera": JSON.parse(JSON.stringify(CAMERA)) });
    });
    var pick = document.getElementById("load-select");
    if (pick) { pick.addEventListener("change", function () { showCase(Number(pick.value)); }); }
  })];

  var conv = document.getElementById("convergence");
  if (conv) {
    var curves = data.convergence.curves, names = Object.keys(curves), lo = Infinity, hi = 0;
    var ct = names.map(function (name) {
      var t = curves[name][0], q = curves[name][1];
      t.forEach(function (s) { if (s > 0) { lo = Math.min(lo, s); hi = Math.max(hi, s); } });
      return { type: "scatter", mode: "lines", line: { shape: "hv", width: name === "overall" ? 3 : 1.6 },
               name: name + " (best " + q[q.length - 1].toPrecision(4) + ")", x: t, y: q };
    });
    var logx = hi > 0 && hi / lo > 100;
    ready.push(Plotly.newPlot(conv, ct, {
      margin: { l: 70, r: 20, t: 10, b: 45 }, legend: { x: 1, xanchor: "right", y: 0, yanchor: "bottom" },
      xaxis: { title: { text: "wall time (s)" + (logx ? ", log scale" : "") }, type: logx ? "log" : "linear" },
      yaxis: { title: { text: data.convergence.ylabel } } }, config));
  }

  // data-status="ready" once both plots are drawn (two animation frames after Plotly resolves)
  Promise.all(ready).then(function () {
    requestAnimationFrame(function () {
      requestAnimationFrame(function () {
        if (document.body.getAttribute("data-status") !== "error") {
          document.body.setAttribute("data-load-ms", performance.now().toFixed(0));
          document.body.setAttribute("data-status", "ready");
        }
      });
    });
  });
  window.hertzfixPage = { select: select, showCase: showCase };
})();
