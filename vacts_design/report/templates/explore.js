// The explorer's plots (explore.html.j2): parallel coordinates with brushing, a scatter of
// any two columns, the wrench sets of the exported designs.  Opened with #selftest, the page
// brushes its first parallel-coordinates axis and records the counts on <body>.
(function () {
  "use strict";
  var body = document.body;
  var el = document.getElementById("explorer-data");
  var D = JSON.parse(el.textContent);
  function unpack(v) {  // {"f8": base64 of little-endian float64} -> numbers (NaN: null)
    if (!v || Array.isArray(v) || typeof v.f8 !== "string") { return v; }
    var bin = atob(v.f8), bytes = new Uint8Array(bin.length);
    for (var i = 0; i < bin.length; i++) { bytes[i] = bin.charCodeAt(i); }
    var view = new DataView(bytes.buffer), out = new Array(bytes.length / 8);
    for (var j = 0; j < out.length; j++) {
      var x = view.getFloat64(8 * j, true);
      out[j] = isFinite(x) ? x : null;
    }
    return out;
  }
  D.columns.forEach(function (c) { c.values = unpack(c.values); });
  var cols = D.columns;
  var n = D.shown;
  var byName = {};
  cols.forEach(function (c) { byName[c.name] = c; });
  body.dataset.rows = String(D.rows);
  body.dataset.shown = String(n);
  body.dataset.errors = String((window.vactsErrors || []).length);
  // WebGL as plotly's regl needs it (scattergl and parcoords ask for these two extensions);
  // a context plotly still cannot use shows its "no-webgl" notice: see noWebglLeft below
  var webgl = (function () {
    try {
      var c = document.createElement("canvas");
      var gl = c.getContext("webgl") || c.getContext("experimental-webgl");
      return !!(gl && gl.getExtension("ANGLE_instanced_arrays") &&
        gl.getExtension("OES_element_index_uint"));
    } catch (e) { return false; }
  })();
  var expected = Number(el.dataset.plots);
  function withoutWebgl() {  // the warning; only the scatter (SVG) counts as a plot
    webgl = false;
    document.getElementById("nowebgl").style.display = "block";
    expected = cols.length ? 1 : 0;
    body.dataset.webgl = "0";
    body.dataset.plotsExpected = String(expected);
  }
  body.dataset.webgl = "1";
  body.dataset.plotsExpected = String(expected);
  if (!webgl) { withoutWebgl(); }
  var config = { displaylogo: false, responsive: true };
  function centred(lo, hi) {  // white at γ = 0, red below, blue above
    if (!(lo < 0 && hi > 0)) { return hi <= 0 ? [[0, "#b2182b"], [1, "#f2f2f2"]] : [[0, "#f2f2f2"], [1, "#2166ac"]]; }
    var f = -lo / (hi - lo);
    return [[0, "#b2182b"], [f, "#f2f2f2"], [1, "#2166ac"]];
  }
  var plots = [];
  var pending = [];

  function range(v) {
    var lo = Infinity, hi = -Infinity, nulls = false;
    for (var i = 0; i < v.length; i++) {
      var x = v[i];
      if (x === null) { nulls = true; continue; }
      if (x < lo) { lo = x; }
      if (x > hi) { hi = x; }
    }
    if (lo === Infinity) { lo = 0; hi = 1; }
    return { lo: lo, hi: hi, nulls: nulls };
  }
  function filled(c) {  // nulls (not computable) drawn below the axis minimum
    var r = range(c.values);
    if (!r.nulls) { return { values: c.values, lo: r.lo, hi: r.hi }; }
    var fill = r.lo - 0.05 * ((r.hi - r.lo) || 1);
    return {
      values: c.values.map(function (x) { return x === null ? fill : x; }),
      lo: fill, hi: r.hi
    };
  }
  function text(c, i) {
    var x = c.values[i];
    if (x === null) { return "—"; }
    return c.ticks ? c.ticks[x] : String(Number(x.toPrecision(5)));
  }

  // ---- parallel coordinates -----------------------------------------------------------
  var pc = document.getElementById("parcoords");
  var dims = cols.map(function (c) {
    var f = filled(c);
    var d = { label: c.short || c.label, values: f.values };
    if (c.ticks) {
      d.tickvals = c.ticks.map(function (_, i) { return i; });
      d.ticktext = c.ticks;
      d.range = [-0.2, c.ticks.length - 0.8];
    } else if (f.lo === f.hi) {
      d.range = [f.lo - 1, f.hi + 1];
    }
    return d;
  });
  var colour = D.colour ? filled(byName[D.colour]) : null;
  function inside(values, cr) {
    if (!cr || !cr.length) { return null; }
    var ranges = Array.isArray(cr[0]) ? cr : [cr];
    return function (i) {
      var x = values[i];
      for (var k = 0; k < ranges.length; k++) {
        if (x >= ranges[k][0] && x <= ranges[k][1]) { return true; }
      }
      return false;
    };
  }
  function selectedRows() {
    if (!pc.data) { return null; }
    var tests = [];
    pc.data[0].dimensions.forEach(function (d) {
      var t = inside(d.values, d.constraintrange);
      if (t) { tests.push(t); }
    });
    if (!tests.length) { return null; }
    var out = [];
    for (var i = 0; i < n; i++) {
      var ok = true;
      for (var k = 0; k < tests.length && ok; k++) { ok = tests[k](i); }
      if (ok) { out.push(i); }
    }
    return out;
  }
  function showSelection() {
    var sel = selectedRows();
    var k = sel === null ? n : sel.length;
    document.getElementById("selection").textContent =
      (sel === null ? "No brush: all " : k.toLocaleString("en-US") + " of ") +
      n.toLocaleString("en-US") + " designs shown" +
      (sel === null ? "." : " are inside the brushes.");
    body.dataset.selected = String(k);
    var sp = document.getElementById("scatterplot");
    if (sp.data) {
      Plotly.restyle(sp, { selectedpoints: [sel] }, [0]);
    }
    return k;
  }
  // room for each axis (its name, its range ends): a narrow window squeezed 17 axes into
  // 30 px each, their labels and numbers running into one another; below this width the
  // plot keeps it and scrolls sideways in its box (the margins and the colour bar: PC_SIDE)
  var PC_AXIS = 46, PC_SIDE = 200;
  pc.style.minWidth = (PC_SIDE + PC_AXIS * dims.length) + "px";
  function axisSpacing() {  // the narrowest gap between neighbouring axes, CSS px
    var xs = Array.prototype.map.call(pc.querySelectorAll("g.y-axis"), function (g) {
      var m = /translate\(([-\d.e]+)/.exec(g.getAttribute("transform") || "");
      return m ? Number(m[1]) : 0;  // (the first axis: no transform)
    }).sort(function (a, b) { return a - b; });
    var gap = Infinity;
    for (var i = 1; i < xs.length; i++) { gap = Math.min(gap, xs[i] - xs[i - 1]); }
    return gap === Infinity ? 0 : Math.round(gap);
  }
  if (webgl && cols.length) {
    var line = { color: "#1f5f99" };
    if (colour) {
      line = {
        color: colour.values, colorscale: centred(colour.lo, colour.hi), showscale: true,
        cmin: colour.lo, cmax: colour.hi, colorbar: { title: { text: byName[D.colour].label } }
      };
    }
    pending.push(Plotly.newPlot(pc, [{ type: "parcoords", line: line, dimensions: dims,
      labelangle: -20, labelside: "top" }],
      { margin: { l: 80, r: 60, t: 70, b: 30 } }, config).then(function () {
      plots.push(pc);
      pc.on("plotly_restyle", showSelection);
    }));
  }

  // ---- scatter ------------------------------------------------------------------------
  var sx = document.getElementById("sx"), sy = document.getElementById("sy"),
    sc = document.getElementById("sc");
  cols.forEach(function (c) {
    [sx, sy, sc].forEach(function (s) {
      var o = document.createElement("option");
      o.value = c.name;
      o.textContent = c.label;
      s.appendChild(o);
    });
  });
  var axisCols = cols.filter(function (c) { return c.kind === "axis"; });
  if (cols.length) {
    sx.value = (axisCols[0] || cols[0]).name;
    sy.value = D.colour || cols[cols.length - 1].name;
    sc.value = byName.status ? "status" : (axisCols[1] || cols[0]).name;
  }
  var hoverCols = axisCols.concat(cols.filter(function (c) {
    return c.kind === "architecture" || c.kind === "status" || c.name === D.colour;
  }));
  function hoverFor(shown) {  // the sweep values, status, γ and the columns plotted, labelled
    var hc = hoverCols.slice();
    shown.forEach(function (c) { if (hc.indexOf(c) < 0) { hc.push(c); } });
    var custom = [];
    for (var i = 0; i < n; i++) {
      custom.push(hc.map(function (c) { return text(c, i); }));
    }
    var template = hc.map(function (c, k) {
      return c.label + ": %{customdata[" + k + "]}";
    }).join("<br>") + "<extra></extra>";
    return { custom: custom, template: template };
  }
  // categories (status, architecture, text-valued axes): one colour each, not a gradient;
  // the statuses and the architectures in the colours of the report's figures
  var NAMED = { ok: "#2ca02c", infeasible: "#d62728", excluded: "#ff7f0e", error: "#7f7f7f",
    ACTS: "#1f77b4", VACTS: "#d62728" };
  var PALETTE = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2",
    "#7f7f7f", "#bcbd22", "#17becf"];
  function categoryScale(c) {  // a step colour scale over the codes 0 .. n-1
    var n = c.ticks.length, out = [];
    c.ticks.forEach(function (t, i) {
      var named = c.kind === "axis" ? undefined : NAMED[t];
      var col = named || PALETTE[i % PALETTE.length];
      out.push([i / n, col], [(i + 1) / n, col]);
    });
    return out;
  }
  function scatterTrace() {
    var cx = byName[sx.value], cy = byName[sy.value], cc = byName[sc.value];
    var marker = {
      size: 5, color: cc.values.map(function (x) { return x === null ? NaN : x; }),
      showscale: true, colorbar: { title: { text: cc.label } },
      colorscale: cc.name === D.colour ? centred(filled(cc).lo, filled(cc).hi) : "Viridis"
    };
    if (cc.ticks) {
      marker.colorscale = categoryScale(cc);
      marker.colorbar.tickvals = cc.ticks.map(function (_, i) { return i; });
      marker.colorbar.ticktext = cc.ticks;
      marker.cmin = -0.5;  // code i in the middle of its step
      marker.cmax = cc.ticks.length - 0.5;
    }
    var sel = selectedRows();
    var hover = hoverFor([cx, cy, cc]);  // (a metric plotted was missing from the hover)
    return {
      type: webgl ? "scattergl" : "scatter", mode: "markers", x: cx.values, y: cy.values,
      marker: marker, customdata: hover.custom, hovertemplate: hover.template,
      selectedpoints: sel,
      unselected: { marker: { opacity: 0.08 } }
    };
  }
  function scatterLayout() {
    var cx = byName[sx.value], cy = byName[sy.value];
    function ax(c) {
      var a = { title: { text: c.label }, zeroline: false };
      if (c.ticks) {
        a.tickvals = c.ticks.map(function (_, i) { return i; });
        a.ticktext = c.ticks;
      }
      return a;
    }
    return { xaxis: ax(cx), yaxis: ax(cy), margin: { t: 20 }, hovermode: "closest" };
  }
  var sp = document.getElementById("scatterplot");
  var redrawn = null;  // the scatter drawn again after a menu changed
  if (cols.length) {
    pending.push(Plotly.newPlot(sp, [scatterTrace()], scatterLayout(), config).then(function () {
      plots.push(sp);
    }));
    [sx, sy, sc].forEach(function (s) {
      s.addEventListener("change", function () {
        redrawn = Plotly.react(sp, [scatterTrace()], scatterLayout(), config);
      });
    });
  }

  // ---- wrench sets --------------------------------------------------------------------
  function sphere(c, r) {
    var x = [], y = [], z = [], I = [], J = [], K = [], nu = 24, nv = 12;
    for (var a = 0; a <= nv; a++) {
      var v = Math.PI * a / nv;
      for (var b = 0; b < nu; b++) {
        var u = 2 * Math.PI * b / nu;
        x.push(c[0] + r * Math.cos(u) * Math.sin(v));
        y.push(c[1] + r * Math.sin(u) * Math.sin(v));
        z.push(c[2] + r * Math.cos(v));
      }
    }
    for (var a2 = 0; a2 < nv; a2++) {
      for (var b2 = 0; b2 < nu; b2++) {
        var p = a2 * nu + b2, q = a2 * nu + (b2 + 1) % nu;
        I.push(p, q); J.push(p + nu, q + nu); K.push(q, p + nu);
      }
    }
    return { x: x, y: y, z: z, i: I, j: J, k: K };
  }
  var holder = document.getElementById("wrenchsets");
  if (holder && webgl) {
    D.designs.forEach(function (group) {
      var row = document.createElement("div");
      row.className = "pair";
      holder.appendChild(row);
      // every box of the row first: a plot laid out while its row held fewer boxes would
      // keep that width (a 3-D scene is sized once) and be cut off by its neighbour
      var divs = group.map(function (w) {
        var box = document.createElement("div");
        var h = document.createElement("h3");
        h.textContent = "design '" + w.label + "' — " + w.architecture +
          (w.gamma === null ? "" : ", γ = " + Number(w.gamma.toPrecision(4)) + " N") +
          (w.projection ? " (force projection)" : "") + (w.note ? " — " + w.note : "");
        var div = document.createElement("div");
        div.className = "plot wrench-plot";
        box.appendChild(h);
        box.appendChild(div);
        row.appendChild(box);
        return div;
      });
      group.forEach(function (w, g) {
        var div = divs[g];
        var traces = [];
        if (w.i.length) {
          traces.push({ type: "mesh3d", x: w.x, y: w.y, z: w.z, i: w.i, j: w.j, k: w.k,
            color: "#9467bd", opacity: 0.3, flatshading: true, name: "W_a", showlegend: true,
            hoverinfo: "skip" });
        } else if (w.x.length) {
          traces.push({ type: "scatter3d", mode: "markers", x: w.x, y: w.y, z: w.z,
            marker: { size: 2, color: "#9467bd" }, name: "W_a corners (flat)" });
        }
        var t = w.task;
        var tx = [], ty = [], tz = [];
        for (var k = 0; k + 2 < t.length; k += 3) { tx.push(t[k]); ty.push(t[k + 1]); tz.push(t[k + 2]); }
        traces.push({ type: "scatter3d", mode: "markers", x: tx, y: ty, z: tz,
          marker: { size: 4, color: "#000" }, name: "task wrench" });
        if (w.gamma !== null && w.centre && w.gamma !== 0) {
          var s = sphere(w.centre, Math.abs(w.gamma));
          traces.push({ type: "mesh3d", x: s.x, y: s.y, z: s.z, i: s.i, j: s.j, k: s.k,
            color: w.gamma > 0 ? "#2ca02c" : "#d62728", opacity: 0.25, showlegend: true,
            name: "γ ball, |γ| = " + Number(Math.abs(w.gamma).toPrecision(3)) + " N",
            hoverinfo: "skip" });
        }
        // the camera further out than plotly's (1.25, 1.25, 1.25): at that distance a tall
        // W_a (equal scale on every axis) ran out of the bottom of its box, cutting off the
        // f_x and f_y axes and their titles
        var scene = { aspectmode: "data", camera: { eye: { x: 1.8, y: 1.8, z: 1.2 } },
          xaxis: { title: { text: "f_x [N]" } }, yaxis: { title: { text: "f_y [N]" } },
          zaxis: { title: { text: "f_z [N]" } } };
        pending.push(Plotly.newPlot(div, traces, { scene: scene, margin: { l: 0, r: 0, t: 10, b: 0 },
          legend: { x: 0, y: 1 } }, config).then(function () { plots.push(div); }));
      });
    });
  }

  // ---- when drawn: count the plots, run the self-test ---------------------------------
  function refused(div) { return !!div.querySelector(".no-webgl"); }  // plotly's notice
  function painted(canvas) {  // some pixel of a (WebGL) canvas is not transparent
    if (!(canvas.width > 0 && canvas.height > 0)) { return false; }
    try {  // (plotly's WebGL canvases keep their drawing buffer: they can be read back)
      var copy = document.createElement("canvas");
      copy.width = canvas.width;
      copy.height = canvas.height;
      var ctx = copy.getContext("2d");
      ctx.drawImage(canvas, 0, 0);
      var px = ctx.getImageData(0, 0, copy.width, copy.height).data;
      for (var i = 3; i < px.length; i += 4) { if (px[i] > 0) { return true; } }
    } catch (e) { return false; }
    return false;
  }
  function drawn(div) {  // a plot whose marks are on the page, not only its axes
    if (refused(div)) { return false; }
    var svg = div.querySelector("svg.main-svg");
    if (!svg || !svg.childNodes.length) { return false; }
    var canvases = div.querySelectorAll("canvas");
    if (!canvases.length) { return div.querySelectorAll(".trace, .point").length > 0; }
    for (var k = 0; k < canvases.length; k++) {
      if (painted(canvases[k])) { return true; }
    }
    return false;
  }
  function noWebglLeft() {
    // WebGL that plotly could not use after all (a context without what regl needs, a
    // blocklisted GPU): its WebGL plots are removed and the scatter drawn again in SVG
    if (!webgl || !plots.some(refused)) { return null; }
    withoutWebgl();
    body.dataset.webglRefused = "1";
    plots.forEach(function (div) {
      Plotly.purge(div);
      div.querySelectorAll(".no-webgl").forEach(function (x) { x.remove(); });
    });
    plots = [];
    if (!cols.length) { return null; }
    return Plotly.newPlot(sp, [scatterTrace()], scatterLayout(), config).then(function () {
      plots.push(sp);
    });
  }
  function clipped(div) {  // laid out wider than its box (its right part hidden)
    var svg = div.querySelector("svg.main-svg");
    return !!svg && svg.getBoundingClientRect().width > div.getBoundingClientRect().width + 1;
  }
  Promise.all(pending).then(noWebglLeft).then(function () {
    body.dataset.plots = String(plots.filter(drawn).length);
    body.dataset.clipped = String(plots.filter(clipped).length);
    body.dataset.axisSpacing = String(axisSpacing());
    var tr = sp.data && sp.data[0], scale = tr && tr.marker && tr.marker.colorscale;
    body.dataset.scatterColours = String(Array.isArray(scale) ?  // the colours of its scale
      new Set(scale.map(function (st) { return st[1]; })).size : 0);
    showSelection();
    if (location.hash === "#selftest" && webgl && cols.length) {
      body.dataset.selectedBefore = body.dataset.selected;
      var v = dims[0].values, r = range(v);
      var mid = r.lo + 0.5 * (r.hi - r.lo);
      return Plotly.restyle(pc, { "dimensions[0].constraintrange": [[r.lo, mid]] }, [0])
        .then(function () {
          body.dataset.selectedAfter = String(showSelection());
          // x and y set to the last two columns (metrics): does the hover name them?
          sx.value = cols[cols.length - 1].name;
          sy.value = cols[cols.length - 2].name;
          sx.dispatchEvent(new Event("change"));
          sy.dispatchEvent(new Event("change"));
          return redrawn;
        }).then(function () {
          var tmpl = sp.data[0].hovertemplate;
          body.dataset.hoverNamesXy = String([sx, sy].every(function (s) {
            return tmpl.indexOf(byName[s.value].label + ": ") >= 0;
          }) ? 1 : 0);
        });
    }
  }).catch(function (e) {
    console.error("explorer: " + (e && e.message ? e.message : e));
  }).then(function () {
    body.dataset.errors = String((window.vactsErrors || []).length);
    body.dataset.explorerReady = "1";
  });
})();
