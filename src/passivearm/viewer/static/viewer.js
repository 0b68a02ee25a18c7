/* passivearm run viewer: the arm at the slider's time, linked plots, singularity map.
   Reads the JSON in <script id="run-data"> (passivearm/viewer/html.py writes it); no
   network. The arm canvas exposes data-t, data-index, data-tip-px, data-tip-py and
   data-transform = [sx, ox, sy, oy] (px = ox + sx x, py = oy - sy y) for tests. */
(function () {
  'use strict';
  var D = JSON.parse(document.getElementById('run-data').textContent);
  var F = D.t.length, n = D.joint_names.length, dim = D.dim, P = n + 2;
  var COL = {active: '#1f4e9c', passive: '#e67e22', locked: '#c0392b', link: '#555555',
             trace: '#2e8b57', target: '#d4a017', grid: '#e6e6e6', text: '#333'};
  var app = document.getElementById('app');
  var state = {k: 0, playing: false, speed: 1, tPlay: D.t[0], last: null};

  function el(tag, attrs, parent, text) {
    var e = document.createElement(tag);
    for (var a in (attrs || {})) { e.setAttribute(a, attrs[a]); }
    if (text !== undefined) { e.textContent = text; }
    if (parent) { parent.appendChild(e); }
    return e;
  }
  function point(k, j) {  // world position of point j (0 base, 1..n joints, n+1 tip)
    var row = D.points[k], o = j * dim;
    return dim === 3 ? [row[o], row[o + 1], row[o + 2]] : [row[o], row[o + 1]];
  }
  function fmt(v, digits) {
    if (v === null || v === undefined || !isFinite(v)) { return '–'; }
    var a = Math.abs(v);
    if (a !== 0 && (a < 1e-3 || a >= 1e4)) { return v.toExponential(2); }
    return v.toFixed(digits === undefined ? 4 : digits);
  }
  function niceTicks(lo, hi, count) {
    var span = hi - lo;
    if (!(span > 0)) { return [lo]; }
    var step = Math.pow(10, Math.floor(Math.log10(span / count)));
    var err = span / count / step;
    if (err >= 7.5) { step *= 10; } else if (err >= 3.5) { step *= 5; } else if (err >= 1.5) { step *= 2; }
    var out = [];
    for (var v = Math.ceil(lo / step) * step; v <= hi + 1e-12 * span; v += step) {
      out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
    }
    return out;
  }
  function tickLabel(v, ticks) {  // as many decimals as the tick step needs
    var step = ticks.length > 1 ? Math.abs(ticks[1] - ticks[0]) : Math.abs(v) || 1;
    var dec = Math.max(0, Math.min(6, -Math.floor(Math.log10(step) + 1e-9)));
    if (Math.abs(v) >= 1e5 || (step < 1e-4 && v !== 0)) { return v.toExponential(1); }
    return v.toFixed(dec);
  }
  function findIndex(t) {  // last sample at or before t (sample and hold)
    var lo = 0, hi = F - 1;
    if (t <= D.t[0]) { return 0; }
    if (t >= D.t[F - 1]) { return F - 1; }
    while (hi - lo > 1) { var mid = (lo + hi) >> 1; if (D.t[mid] <= t + 1e-12) { lo = mid; } else { hi = mid; } }
    return lo;
  }
  function setupCanvas(c) {
    var r = c.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    var w = Math.max(1, Math.round(r.width)), h = Math.max(1, Math.round(r.height));
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) {
      c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    }
    var g = c.getContext('2d');
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    return {g: g, w: w, h: h};
  }

  // ---- layout ---------------------------------------------------------------------------
  var leftCol = el('section', {}, app);
  var left = el('div', {'class': 'panel'}, leftCol);
  el('h2', {}, left, D.kind === 'spatial' ? 'arm (3-D: drag to turn, wheel to zoom, right-drag to pan)' : 'arm');
  var wrap = el('div', {id: 'arm-wrap'}, left);
  var controls = el('div', {'class': 'controls'}, left);
  var playBtn = el('button', {id: 'play', type: 'button'}, controls, '▶ Play');
  var slider = el('input', {id: 'slider', type: 'range', min: '0', max: String(F - 1), step: '1', value: '0',
                            'aria-label': 'time'}, controls);
  var timeLbl = el('span', {id: 'time'}, controls);
  var spLbl = el('label', {}, controls, 'speed ');
  var speedSel = el('select', {id: 'speed'}, spLbl);
  [0.05, 0.1, 0.25, 0.5, 1, 2, 4].forEach(function (s) {
    var o = el('option', {value: String(s)}, speedSel, s + '×'); if (s === 1) { o.selected = true; }
  });
  var legend = el('div', {'class': 'legend'}, left);
  function legendItem(cls, text) { var s = el('span', {}, legend); el('i', {'class': 'sym ' + cls}, s); s.appendChild(document.createTextNode(text)); }
  legendItem('active', 'active joint (motor)');
  var anyBrake = D.brakes.some(function (b) { return b; });
  legendItem('passive', anyBrake ? 'passive joint, brake released' : 'passive joint (free)');
  if (anyBrake) { legendItem('locked', 'passive joint, brake locked'); }
  legendItem('trace', D.tracked_name + ' path so far');
  if (D.target) { legendItem('target', D.goal ? 'goal' : 'target (reference)'); }
  var status = el('div', {'class': 'status', id: 'status'}, left);

  var right = el('section', {}, app);
  var mapCanvas = null, mapTitle = null;
  if (D.map) {
    var mp = el('div', {'class': 'panel', style: 'margin-top:.8rem'}, leftCol);
    mapTitle = el('h2', {}, mp, 'dynamic-singularity map');
    mapCanvas = el('canvas', {id: 'map'}, mp);
    el('p', {'class': 'note'}, mp, 'Colour: the singularity measure mu of controlling ' +
       D.map.controlled.join(', ') + ' at each tip position (blue < 0 < red; black: mu = 0, ' +
       'where the coupling cannot move the controlled coordinate). Drawn for the ' +
       'inverse-kinematics branch the arm is on at the slider\u2019s time; grey line: the whole tip path, green: so far.');
  }
  var plotPanel = el('div', {'class': 'panel plots'}, right);
  el('h2', {}, plotPanel, 'time series (click or drag to seek)');
  var plots = D.series.map(function (grp, i) {
    el('div', {'class': 'hint'}, plotPanel, grp.title + (grp.unit ? ' [' + grp.unit + ']' : ''));
    return {grp: grp, c: el('canvas', {id: 'plot' + i, 'data-title': grp.title}, plotPanel)};
  });

  // ---- the planar (or projected) arm view on a 2-D canvas -------------------------------
  var armCanvas = null, view3d = null;
  var proj = dim === 3 ? function (p) { return [p[0], p[2]]; } : function (p) { return p; };
  function draw2d(k) {
    var S = setupCanvas(armCanvas), g = S.g, w = S.w, h = S.h;
    var lo = proj(D.bounds[0]), hi = proj(D.bounds[1]);
    var pad = 22, sx = Math.min((w - 2 * pad) / (hi[0] - lo[0]), (h - 2 * pad) / (hi[1] - lo[1]));
    var ox = (w - sx * (hi[0] - lo[0])) / 2 - sx * lo[0];
    var oy = (h + sx * (hi[1] - lo[1])) / 2 + sx * lo[1];
    function X(p) { return ox + sx * p[0]; } function Y(p) { return oy - sx * p[1]; }
    g.clearRect(0, 0, w, h); g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
    // grid with labels (m)
    var xl = [(0 - ox) / sx, (w - ox) / sx], yl = [(oy - h) / sx, oy / sx];
    g.font = '10px sans-serif'; g.lineWidth = 1;
    var gx = niceTicks(xl[0], xl[1], 8), gy = niceTicks(yl[0], yl[1], 6);
    gx.forEach(function (v) {
      g.strokeStyle = v === 0 ? '#c8c8c8' : COL.grid; g.beginPath(); g.moveTo(X([v, 0]), 0); g.lineTo(X([v, 0]), h); g.stroke();
      g.fillStyle = '#888'; g.fillText(tickLabel(v, gx), X([v, 0]) + 2, h - 3);
    });
    gy.forEach(function (v) {
      g.strokeStyle = v === 0 ? '#c8c8c8' : COL.grid; g.beginPath(); g.moveTo(0, Y([0, v])); g.lineTo(w, Y([0, v])); g.stroke();
      g.fillStyle = '#888'; g.fillText(tickLabel(v, gy), 2, Y([0, v]) - 2);
    });
    var pa = D.plane_axes || ['x', 'y'];
    g.textAlign = 'right'; g.fillStyle = '#888';
    g.fillText(dim === 3 ? 'x [m] →, z [m] ↑ (projection)' : pa[0] + ' [m] →, ' + pa[1] + ' [m] ↑', w - 6, 12);
    g.textAlign = 'left';
    // target
    if (D.target) {
      var tg = D.target[k];
      var tx = tg[0], ty = dim === 3 ? tg[2] : tg[1];
      g.strokeStyle = COL.target; g.lineWidth = 1.6; g.setLineDash([6, 4]);
      if (tx !== null && ty !== null) { star(g, X([tx, ty]), Y([tx, ty]), 9); }
      else if (ty !== null) { g.beginPath(); g.moveTo(0, Y([0, ty])); g.lineTo(w, Y([0, ty])); g.stroke(); }
      else if (tx !== null) { g.beginPath(); g.moveTo(X([tx, 0]), 0); g.lineTo(X([tx, 0]), h); g.stroke(); }
      g.setLineDash([]);
    }
    // path of the tracked point so far
    g.strokeStyle = COL.trace; g.lineWidth = 1.5; g.beginPath();
    for (var i = 0; i <= k; i++) { var q = proj(D.tracked[i]); if (i === 0) { g.moveTo(X(q), Y(q)); } else { g.lineTo(X(q), Y(q)); } }
    g.stroke();
    // base
    var b = proj(point(k, 0));
    g.fillStyle = '#222'; g.fillRect(X(b) - 9, Y(b) - 9, 18, 18);
    // links
    g.strokeStyle = COL.link; g.lineWidth = 7; g.lineCap = 'round'; g.beginPath();
    for (var j = 0; j < P; j++) { var pj = proj(point(k, j)); if (j === 0) { g.moveTo(X(pj), Y(pj)); } else { g.lineTo(X(pj), Y(pj)); } }
    g.stroke();
    // joints
    for (j = 0; j < n; j++) {
      var o = proj(point(k, j + 1)), cx = X(o), cy = Y(o);
      if (!D.passive[j]) {
        disc(g, cx, cy, 8, COL.active, '#fff', 2);
      } else if (D.locked[k][j]) {
        g.fillStyle = COL.locked; g.fillRect(cx - 8, cy - 8, 16, 16); g.strokeStyle = '#000'; g.lineWidth = 1.2; g.strokeRect(cx - 8, cy - 8, 16, 16);
      } else {
        disc(g, cx, cy, 7.5, '#fff', COL.passive, 3.5);
      }
      g.fillStyle = COL.text; g.font = '11px sans-serif'; g.fillText(D.joint_names[j], cx + 11, cy - 9);
    }
    // tip
    var tip = proj(point(k, P - 1)), tpx = X(tip), tpy = Y(tip);
    disc(g, tpx, tpy, 4.5, '#000', '#000', 0);
    // time stamp
    var stamp = 't = ' + D.t[k].toFixed(3) + ' s' + (state.speed !== 1 ? '  (' + state.speed + '× speed)' : '');
    g.font = 'bold 13px ui-monospace,monospace';
    g.fillStyle = 'rgba(255,255,255,0.88)'; g.fillRect(4, 3, g.measureText(stamp).width + 12, 21);
    g.fillStyle = '#000'; g.fillText(stamp, 10, 18);
    armCanvas.dataset.t = String(D.t[k]);
    armCanvas.dataset.index = String(D.index[k]);
    armCanvas.dataset.tipPx = String(tpx);
    armCanvas.dataset.tipPy = String(tpy);
    armCanvas.dataset.transform = JSON.stringify([sx, ox, sx, oy]);
  }
  function disc(g, x, y, r, fill, stroke, lw) {
    g.beginPath(); g.arc(x, y, r, 0, 2 * Math.PI); g.fillStyle = fill; g.fill();
    if (lw > 0) { g.lineWidth = lw; g.strokeStyle = stroke; g.stroke(); }
  }
  function star(g, x, y, r) {
    g.save(); g.setLineDash([]); g.beginPath();
    for (var i = 0; i < 10; i++) { var a = -Math.PI / 2 + i * Math.PI / 5, rr = i % 2 ? r * 0.45 : r; g.lineTo(x + rr * Math.cos(a), y + rr * Math.sin(a)); }
    g.closePath(); g.fillStyle = COL.target; g.fill(); g.lineWidth = 1; g.strokeStyle = '#000'; g.stroke(); g.restore();
  }

  // ---- the spatial arm in WebGL (three.js) --------------------------------------------
  function make3d() {
    var T = window.THREE;
    var box = el('div', {id: 'arm3d'}, wrap);
    var renderer = new T.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
    renderer.setPixelRatio(window.devicePixelRatio || 1);
    box.appendChild(renderer.domElement);
    var scene = new T.Scene(); scene.background = new T.Color(0xffffff);
    var lo = D.bounds[0], hi = D.bounds[1];
    var c = new T.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
    var span = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]);
    var cam = new T.PerspectiveCamera(40, 4 / 3, span / 100, span * 100);
    cam.up.set(0, 0, 1);
    cam.position.set(c.x + 1.05 * span, c.y - 1.3 * span, c.z + 0.7 * span);
    var ctl = new T.OrbitControls(cam, renderer.domElement);
    ctl.target.copy(c); ctl.update();
    scene.add(new T.AmbientLight(0xffffff, 0.75));
    var sun = new T.DirectionalLight(0xffffff, 1.6); sun.position.set(1, -1.5, 2); scene.add(sun);
    var grid = new T.GridHelper(2 * span, 20, 0xbbbbbb, 0xe4e4e4); grid.rotation.x = Math.PI / 2;
    grid.position.set(c.x, c.y, Math.min(0, lo[2])); scene.add(grid);
    scene.add(new T.AxesHelper(span * 0.25));
    var rl = span * 0.018, rj = span * 0.03;
    var mat = function (col) { return new T.MeshStandardMaterial({color: col, roughness: 0.55, metalness: 0.1}); };
    var base = new T.Mesh(new T.BoxGeometry(rj * 2.4, rj * 2.4, rj * 1.2), mat(0x222222)); scene.add(base);
    var links = [];
    for (var i = 0; i < P - 1; i++) { var m = new T.Mesh(new T.CylinderGeometry(rl, rl, 1, 16), mat(0x666666)); scene.add(m); links.push(m); }
    var joints = [];
    for (var j = 0; j < n; j++) {
      var grp = new T.Group();
      var act = new T.Mesh(new T.CylinderGeometry(rj, rj, rj * 2.6, 24), mat(0x1f4e9c));
      var ring = new T.Mesh(new T.TorusGeometry(rj * 1.05, rj * 0.35, 12, 32), mat(0xe67e22));
      var ball = new T.Mesh(new T.SphereGeometry(rj * 0.75, 20, 14), mat(0xffffff));
      var lockb = new T.Mesh(new T.BoxGeometry(rj * 2.2, rj * 2.2, rj * 2.2), mat(0xc0392b));
      ring.rotation.x = Math.PI / 2;  // the torus' normal along the group's y (the joint axis)
      grp.add(act); grp.add(ring); grp.add(ball); grp.add(lockb); scene.add(grp);
      joints.push({g: grp, act: act, ring: ring, ball: ball, lock: lockb});
    }
    var tip = new T.Mesh(new T.SphereGeometry(rj * 0.55, 16, 12), mat(0x000000)); scene.add(tip);
    var pos = new Float32Array(F * 3);
    for (i = 0; i < F; i++) { pos[3 * i] = D.tracked[i][0]; pos[3 * i + 1] = D.tracked[i][1]; pos[3 * i + 2] = D.tracked[i][2]; }
    var tg = new T.BufferGeometry(); tg.setAttribute('position', new T.Float32BufferAttribute(pos, 3));
    var trace = new T.Line(tg, new T.LineBasicMaterial({color: 0x2e8b57})); scene.add(trace);
    var target = null;
    if (D.target) { target = new T.Mesh(new T.SphereGeometry(rj * 0.7, 16, 12), new T.MeshBasicMaterial({color: 0xd4a017})); scene.add(target); }
    var Yax = new T.Vector3(0, 1, 0);
    function resize() {
      var r = box.getBoundingClientRect();
      renderer.setSize(Math.max(1, r.width), Math.max(1, r.height), false);
      cam.aspect = Math.max(1, r.width) / Math.max(1, r.height); cam.updateProjectionMatrix();
    }
    function update(k) {
      var b0 = point(k, 0); base.position.set(b0[0], b0[1], b0[2] - rj * 0.6);
      for (var i = 0; i < P - 1; i++) {
        var a = new T.Vector3().fromArray(point(k, i)), b = new T.Vector3().fromArray(point(k, i + 1));
        var dv = b.clone().sub(a), len = dv.length(), m = links[i];
        m.visible = len > 1e-9;
        if (m.visible) { m.position.copy(a).add(b).multiplyScalar(0.5); m.quaternion.setFromUnitVectors(Yax, dv.normalize()); m.scale.set(1, len, 1); }
      }
      for (var j = 0; j < n; j++) {
        var J = joints[j], o = point(k, j + 1), ax = D.axes[k];
        J.g.position.set(o[0], o[1], o[2]);
        J.g.quaternion.setFromUnitVectors(Yax, new T.Vector3(ax[3 * j], ax[3 * j + 1], ax[3 * j + 2]).normalize());
        var passive = !!D.passive[j], locked = passive && !!D.locked[k][j];
        J.act.visible = !passive; J.ring.visible = passive && !locked; J.ball.visible = passive && !locked; J.lock.visible = locked;
      }
      var tp = point(k, P - 1); tip.position.set(tp[0], tp[1], tp[2]);
      trace.geometry.setDrawRange(0, k + 1);
      if (target) {
        var t3 = D.target[k], tr = D.tracked[k];
        target.position.set(t3[0] === null ? tr[0] : t3[0], t3[1] === null ? tr[1] : t3[1], t3[2] === null ? tr[2] : t3[2]);
      }
      render();
      box.dataset.t = String(D.t[k]); box.dataset.index = String(D.index[k]);
    }
    function render() { renderer.render(scene, cam); }
    ctl.addEventListener('change', render);
    return {resize: resize, update: update, box: box};
  }

  if (D.kind === 'spatial' && window.THREE) {
    try { view3d = make3d(); } catch (e) {
      view3d = null;
      el('p', {'class': 'note'}, left, 'WebGL is not available here (' + e.message + '); showing the x-z projection.');
    }
  }
  if (!view3d) { armCanvas = el('canvas', {id: 'arm'}, wrap); }

  // ---- plots -------------------------------------------------------------------------
  var t0 = D.t[0], t1 = D.t[F - 1] > D.t[0] ? D.t[F - 1] : D.t[0] + 1;
  function plotBackground(p, w, h) {
    // axes, grid and every line, drawn once per size into an offscreen canvas
    var grp = p.grp, dpr = window.devicePixelRatio || 1;
    var L = 54, R = 16, T = 16, B = 16;
    // legend: one label per line ("name = value"), wrapped into rows above the plot
    var probe = document.createElement('canvas').getContext('2d'); probe.font = '10px sans-serif';
    var slots = [], lx = L + 4, row = 0;
    grp.lines.forEach(function (ln) {
      var wl = probe.measureText(ln.name + ' = -0.00000e-0').width + 12;
      if (lx + wl > w - R && lx > L + 4) { row += 1; lx = L + 4; }
      slots.push([lx, 11 + 12 * row]); lx += wl;
    });
    T = 16 + 12 * row;
    var lo = Infinity, hi = -Infinity;
    if (grp.ylim) { lo = grp.ylim[0]; hi = grp.ylim[1]; } else {
      grp.lines.forEach(function (ln) { ln.y.forEach(function (v) { if (v !== null) { if (v < lo) { lo = v; } if (v > hi) { hi = v; } } }); });
      if (grp.zero) { lo = Math.min(lo, 0); hi = Math.max(hi, 0); }
      if (!isFinite(lo)) { lo = -1; hi = 1; }
      if (hi - lo < 1e-12) { lo -= 0.5 * (Math.abs(lo) || 1); hi += 0.5 * (Math.abs(hi) || 1); }
      var padv = 0.06 * (hi - lo); lo -= padv; hi += padv;
    }
    var X = function (t) { return L + (w - L - R) * (t - t0) / (t1 - t0); };
    var Y = function (v) { return T + (h - T - B) * (hi - v) / (hi - lo); };
    var c = document.createElement('canvas'); c.width = Math.round(w * dpr); c.height = Math.round(h * dpr);
    var g = c.getContext('2d'); g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
    g.font = '10px sans-serif'; g.lineWidth = 1;
    var yt = niceTicks(lo, hi, 4), xt = niceTicks(t0, t1, 8);
    yt.forEach(function (v) {
      g.strokeStyle = COL.grid; g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(w - R, Y(v)); g.stroke();
      g.fillStyle = '#777'; g.textAlign = 'right'; g.fillText(tickLabel(v, yt), L - 4, Y(v) + 3);
    });
    g.textAlign = 'center';
    xt.forEach(function (v) {
      g.strokeStyle = COL.grid; g.beginPath(); g.moveTo(X(v), T); g.lineTo(X(v), h - B); g.stroke();
      g.fillStyle = '#777'; g.fillText(tickLabel(v, xt), X(v), h - 4);
    });
    g.textAlign = 'left';
    if (grp.zero) { g.strokeStyle = '#000'; g.beginPath(); g.moveTo(L, Y(0)); g.lineTo(w - R, Y(0)); g.stroke(); }
    g.strokeStyle = '#999'; g.strokeRect(L, T, w - L - R, h - T - B);
    grp.lines.forEach(function (ln) {
      g.strokeStyle = ln.color; g.lineWidth = 1.4; g.setLineDash(ln.dash ? [5, 3] : []);
      g.beginPath(); var pen = false;
      for (var i = 0; i < F; i++) {
        var v = ln.y[i]; if (v === null) { pen = false; continue; }
        if (!pen) { g.moveTo(X(D.t[i]), Y(v)); pen = true; }
        else if (grp.step) { g.lineTo(X(D.t[i]), Y(ln.y[i - 1])); g.lineTo(X(D.t[i]), Y(v)); }
        else { g.lineTo(X(D.t[i]), Y(v)); }
      }
      g.stroke(); g.setLineDash([]);
    });
    return {c: c, w: w, h: h, dpr: dpr, X: X, Y: Y, L: L, R: R, T: T, B: B, slots: slots, rows: row};
  }
  function drawPlot(p, k) {
    var S = setupCanvas(p.c), g = S.g, w = S.w, h = S.h, grp = p.grp;
    var dpr = window.devicePixelRatio || 1;
    if (!p.bg || p.bg.w !== w || p.bg.h !== h || p.bg.dpr !== dpr) {
      p.bg = plotBackground(p, w, h);
      var want = 120 + 12 * p.bg.rows;  // taller plot for a legend of several rows
      if (Math.abs(h - want) > 1) { p.c.style.height = want + 'px'; return drawPlot(p, k); }
    }
    var bg = p.bg, X = bg.X, Y = bg.Y;
    g.clearRect(0, 0, w, h); g.drawImage(bg.c, 0, 0, w, h);
    grp.lines.forEach(function (ln, i) {
      var val = ln.y[k];
      if (val !== null) { disc(g, X(D.t[k]), Y(val), 2.6, ln.color, ln.color, 0); }
      var label = ln.name + ' = ' + (grp.step ? (val ? 'locked' : 'released') : fmt(val));
      g.fillStyle = ln.color; g.font = '10px sans-serif'; g.fillText(label, bg.slots[i][0], bg.slots[i][1]);
    });
    g.strokeStyle = '#000'; g.lineWidth = 1.2; g.beginPath(); g.moveTo(X(D.t[k]), bg.T); g.lineTo(X(D.t[k]), h - bg.B); g.stroke();
    p.X = X; p.L = bg.L; p.R = bg.R; p.w = w;
  }
  plots.forEach(function (p) {
    function seek(ev) {
      var r = p.c.getBoundingClientRect(), x = ev.clientX - r.left;
      var t = t0 + (x - p.L) / (p.w - p.L - p.R) * (t1 - t0);
      pause(); show(findIndex(t));
    }
    p.c.addEventListener('mousedown', function (ev) { seek(ev); p.drag = true; });
    p.c.addEventListener('mousemove', function (ev) { if (p.drag && ev.buttons) { seek(ev); } else { p.drag = false; } });
    p.c.addEventListener('mouseup', function () { p.drag = false; });
  });

  // ---- singularity map -------------------------------------------------------------------
  var mapImages = {};
  function rdbu(v) {  // RdBu reversed: -1 dark blue, 0 white, +1 dark red
    var stops = [[-1, 5, 48, 97], [-0.5, 67, 147, 195], [0, 247, 247, 247], [0.5, 214, 96, 77], [1, 103, 0, 31]];
    v = Math.max(-1, Math.min(1, v));
    for (var i = 1; i < stops.length; i++) {
      if (v <= stops[i][0]) {
        var a = stops[i - 1], b = stops[i], f = (v - a[0]) / (b[0] - a[0]);
        return [a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2]), a[3] + f * (b[3] - a[3])];
      }
    }
    return stops[stops.length - 1].slice(1);
  }
  function mapImage(branch) {
    if (mapImages[branch]) { return mapImages[branch]; }
    var M = D.map.maps[branch], ny = M.length, nx = M[0].length;
    var c = document.createElement('canvas'); c.width = nx; c.height = ny;
    var g = c.getContext('2d'), img = g.createImageData(nx, ny);
    for (var j = 0; j < ny; j++) {
      for (var i = 0; i < nx; i++) {
        var v = M[j][i], o = 4 * ((ny - 1 - j) * nx + i);
        if (v === null) { img.data[o] = 238; img.data[o + 1] = 238; img.data[o + 2] = 238; img.data[o + 3] = 255; continue; }
        var zero = false;
        [[1, 0], [0, 1]].forEach(function (dd) {
          var jj = j + dd[1], ii = i + dd[0];
          if (jj < ny && ii < nx && M[jj][ii] !== null && (M[jj][ii] > 0) !== (v > 0)) { zero = true; }
        });
        var rgb = zero ? [0, 0, 0] : rdbu(v);
        img.data[o] = rgb[0]; img.data[o + 1] = rgb[1]; img.data[o + 2] = rgb[2]; img.data[o + 3] = 255;
      }
    }
    g.putImageData(img, 0, 0);
    mapImages[branch] = c;
    return c;
  }
  function drawMap(k) {
    var S = setupCanvas(mapCanvas), g = S.g, w = S.w, h = S.h;
    var xs = D.map.xs, ys = D.map.ys, branch = String(D.map.branch[k]);
    var bar = 26, size = Math.min(w, h - bar);
    var ox = (w - size) / 2, sx = size / (xs[xs.length - 1] - xs[0]);
    var X = function (x) { return ox + (x - xs[0]) * sx; }, Y = function (y) { return size - (y - ys[0]) * sx; };
    g.clearRect(0, 0, w, h); g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
    g.imageSmoothingEnabled = false;
    var dx = (xs[1] - xs[0]) * sx / 2;
    g.drawImage(mapImage(branch), X(xs[0]) - dx, Y(ys[ys.length - 1]) - dx, size + 2 * dx, size + 2 * dx);
    g.strokeStyle = 'rgba(60,60,60,0.55)'; g.lineWidth = 1; g.beginPath();
    for (var i = 0; i < F; i++) { var p = D.tracked[i]; if (i === 0) { g.moveTo(X(p[0]), Y(p[1])); } else { g.lineTo(X(p[0]), Y(p[1])); } }
    g.stroke();
    [['#fff', 5], [COL.trace, 2.4]].forEach(function (st) {
      g.strokeStyle = st[0]; g.lineWidth = st[1]; g.lineCap = 'round'; g.beginPath();
      for (var i = 0; i <= k; i++) { var q = D.tracked[i]; if (i === 0) { g.moveTo(X(q[0]), Y(q[1])); } else { g.lineTo(X(q[0]), Y(q[1])); } }
      g.stroke();
    });
    p = D.tracked[k]; disc(g, X(p[0]), Y(p[1]), 4.5, '#000', '#fff', 1.5);
    disc(g, X(0), Y(0), 3, '#000', '#000', 0);
    // colour bar
    var by = h - bar + 6, bw = Math.min(260, w - 80), bx = (w - bw) / 2;
    for (i = 0; i < bw; i++) { var rgb = rdbu(-1 + 2 * i / (bw - 1)); g.fillStyle = 'rgb(' + rgb.map(Math.round).join(',') + ')'; g.fillRect(bx + i, by, 1.5, 8); }
    g.fillStyle = '#333'; g.font = '10px sans-serif'; g.textAlign = 'center';
    g.fillText('-1', bx, by + 19); g.fillText('0', bx + bw / 2, by + 19); g.fillText('+1', bx + bw, by + 19);
    g.fillText('mu', bx + bw + 18, by + 8); g.textAlign = 'left';
    var jn = D.joint_names[1] || 'q2';
    mapTitle.textContent = 'dynamic-singularity map of ' + D.map.controlled.join(', ') + ' controlled, branch ' +
      (branch === '1' ? '+1 (' + jn + ' ≥ 0)' : '−1 (' + jn + ' < 0)') + ', tip x-y [m]';
    mapCanvas.dataset.branch = branch;
  }

  // ---- time, playback ----------------------------------------------------------------
  function show(k) {
    k = Math.max(0, Math.min(F - 1, k | 0));
    state.k = k;
    slider.value = String(k);
    timeLbl.textContent = 't = ' + D.t[k].toFixed(3) + ' / ' + D.t[F - 1].toFixed(3) + ' s';
    if (view3d) { view3d.update(k); } else { draw2d(k); }
    plots.forEach(function (p) { drawPlot(p, k); });
    if (mapCanvas) { drawMap(k); }
    // names are text: written with textContent / text nodes, never parsed as HTML
    status.textContent = '';
    for (var j = 0, shown = 0; j < n; j++) {
      var locked = !!(D.brakes[j] && D.locked[k][j]), text = null;
      if (D.brakes[j]) { text = D.joint_names[j] + (locked ? ': brake LOCKED' : ': brake released'); }
      else if (D.passive[j]) { text = D.joint_names[j] + ': passive, no brake'; }
      if (text === null) { continue; }
      if (shown++) { status.appendChild(document.createTextNode(' \u00a0\u00b7\u00a0 ')); }
      if (locked) { el('span', {'class': 'lockedtxt'}, status, text); }
      else { status.appendChild(document.createTextNode(text)); }
    }
    app.dataset.t = String(D.t[k]); app.dataset.index = String(D.index[k]); app.dataset.playing = state.playing ? '1' : '0';
  }
  function frame(now) {
    if (!state.playing) { return; }
    if (state.last !== null) { state.tPlay += (now - state.last) / 1000 * state.speed; }
    state.last = now;
    if (state.tPlay >= D.t[F - 1]) { show(F - 1); pause(); return; }
    show(findIndex(state.tPlay));
    window.requestAnimationFrame(frame);
  }
  function play() {
    if (state.playing) { return; }
    if (state.k >= F - 1) { state.k = 0; }
    state.playing = true; state.tPlay = D.t[state.k]; state.last = null;
    playBtn.textContent = '❚❚ Pause'; playBtn.classList.add('secondary');
    app.dataset.playing = '1';
    window.requestAnimationFrame(frame);
  }
  function pause() {
    state.playing = false; playBtn.textContent = state.k >= F - 1 ? '↻ Replay' : '▶ Play';
    playBtn.classList.remove('secondary'); app.dataset.playing = '0';
  }
  playBtn.addEventListener('click', function () { if (state.playing) { pause(); } else { play(); } });
  slider.addEventListener('input', function () { pause(); show(parseInt(slider.value, 10)); });
  speedSel.addEventListener('change', function () { state.speed = parseFloat(speedSel.value); if (!state.playing) { show(state.k); } });
  document.addEventListener('keydown', function (ev) {
    if (ev.target && ev.target.tagName === 'SELECT') { return; }
    if (ev.key === ' ') { ev.preventDefault(); if (state.playing) { pause(); } else { play(); } }
    else if (ev.key === 'ArrowRight' && ev.target !== slider) { pause(); show(state.k + 1); }
    else if (ev.key === 'ArrowLeft' && ev.target !== slider) { pause(); show(state.k - 1); }
  });
  function relayout() { if (view3d) { view3d.resize(); } show(state.k); }
  window.addEventListener('resize', relayout);
  window.passivearmViewer = {show: show, play: play, pause: pause, findIndex: findIndex,
                             state: function () { return {k: state.k, t: D.t[state.k], playing: state.playing, speed: state.speed}; }};
  relayout();
})();
