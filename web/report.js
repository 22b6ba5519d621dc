// sinsid report front end (docs/report.md). Embedded into the HTML by
// src/report/report.cpp together with uPlot and the run's data. It decodes the
// data columns, renders every figure of data.figures with uPlot, and writes a
// machine-readable status into <pre id="sinsid-status"> for the browser test
// (tests/report/report_browser.sh): figure count, series lengths, errors and
// the time to the last rendered figure.
(function () {
  'use strict';
  const t0 = performance.now();
  const status = { done: false, figures: 0, expected: 0, omitted: 0, series: [], errors: [], first_ms: null, ready_ms: null, decode_ms: null, figure_ms: {} };
  const statusEl = document.getElementById('sinsid-status');
  function writeStatus() { statusEl.textContent = JSON.stringify(status); }
  function fail(msg) { status.errors.push(String(msg)); writeStatus(); }
  // Every console error, uncaught exception, rejected promise and blocked
  // request (CSP) is recorded; the test fails on any of them.
  window.addEventListener('error', (e) => fail('error: ' + e.message + ' at ' + e.filename + ':' + e.lineno));
  window.addEventListener('unhandledrejection', (e) => fail('unhandled rejection: ' + ((e.reason && e.reason.stack) || e.reason)));
  document.addEventListener('securitypolicyviolation', (e) => fail('blocked by CSP: ' + e.violatedDirective + ' ' + e.blockedURI));
  const consoleError = console.error.bind(console);
  console.error = function (...a) { fail('console.error: ' + a.join(' ')); consoleError(...a); };

  // ---- Column codec (src/report/encode.cpp) --------------------------------
  function b64ToBytes(s) {
    const bin = atob(s);
    const n = bin.length;
    const u = new Uint8Array(n);
    for (let i = 0; i < n; i++) u[i] = bin.charCodeAt(i);
    return u;
  }
  async function inflate(bytes) {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream('deflate'));
    return new Uint8Array(await new Response(stream).arrayBuffer());
  }
  // Quantized, delta-coded, zigzag-mapped, byte planes: x_i = o + s * k_i.
  async function decodeColumn(c, wide) {
    const p = await inflate(b64ToBytes(c.z));
    const n = c.n, nb = c.b, s = c.s, o = c.o;
    if (p.length !== n * nb) throw new Error('column size mismatch: ' + p.length + ' bytes for ' + n + ' x ' + nb);
    const out = wide ? new Float64Array(n) : new Float32Array(n);
    const nan = nb === 4 ? 0xFFFFFFFF : nb === 2 ? 0xFFFF : 0xFF;
    const n2 = 2 * n, n3 = 3 * n;
    let k = 0;
    for (let i = 0; i < n; i++) {
      let z = p[i];
      if (nb > 1) z |= p[n + i] << 8;
      if (nb > 2) z = (z | (p[n2 + i] << 16) | (p[n3 + i] << 24)) >>> 0;
      if (z === nan) { out[i] = NaN; continue; }
      k += (z & 1) ? -(z + 1) / 2 : z / 2;
      out[i] = o + s * k;
    }
    return out;
  }

  // ---- Display decimation with min/max envelopes ------------------------------
  function lowerBound(a, x) {
    let lo = 0, hi = a.length;
    while (lo < hi) { const m = (lo + hi) >>> 1; if (a[m] < x) lo = m + 1; else hi = m; }
    return lo;
  }
  // Points of (xs, ys) for the view [x0, x1] at `buckets` columns: all points
  // when few, else per column the minimum and the maximum in their time order
  // (the drawn line then covers exactly the envelope of the full signal).
  // NaN becomes null (a gap).
  function decimate(xs, ys, x0, x1, buckets) {
    const i0 = Math.max(0, lowerBound(xs, x0) - 1), i1 = Math.min(xs.length, lowerBound(xs, x1) + 1);
    const xo = [], yo = [];
    if (i1 - i0 <= 4 * buckets) {
      for (let i = i0; i < i1; i++) { xo.push(xs[i]); const v = ys[i]; yo.push(v === v ? v : null); }
      return [xo, yo];
    }
    const w = (x1 - x0) / buckets;
    let i = i0;
    while (i < i1) {
      const b = Math.floor((xs[i] - x0) / w);
      const end = x0 + (b + 1) * w;
      let jmin = -1, jmax = -1, vmin = Infinity, vmax = -Infinity, gap = false, j = i;
      for (; j < i1 && xs[j] < end; j++) {
        const v = ys[j];
        if (v !== v) { gap = true; continue; }
        if (v < vmin) { vmin = v; jmin = j; }
        if (v > vmax) { vmax = v; jmax = j; }
      }
      if (j === i) j = i + 1;
      if (jmin < 0) { xo.push(xs[i]); yo.push(null); }
      else {
        if (jmin === jmax) { xo.push(xs[jmin]); yo.push(vmin); }
        else if (jmin < jmax) { xo.push(xs[jmin], xs[jmax]); yo.push(vmin, vmax); }
        else { xo.push(xs[jmax], xs[jmin]); yo.push(vmax, vmin); }
        if (gap) { xo.push(xs[j - 1]); yo.push(null); }
      }
      i = j;
    }
    return [xo, yo];
  }
  // Align per-series (x, y) on the union of their x values; `undefined` where a
  // series has no sample (uPlot connects over it), null where it has a gap.
  function align(parts) {
    if (parts.length === 1) return [parts[0][0], parts[0][1]];
    let all = [];
    for (const p of parts) all = all.concat(p[0]);
    all.sort((a, b) => a - b);
    const xu = [];
    for (const x of all) if (xu.length === 0 || x !== xu[xu.length - 1]) xu.push(x);
    const out = [xu];
    for (const [xs, ys] of parts) {
      const y = new Array(xu.length);
      let j = 0;
      for (let i = 0; i < xs.length; i++) {
        while (xu[j] < xs[i]) j++;
        y[j] = ys[i];
      }
      out.push(y);
    }
    return out;
  }

  // ---- Figures --------------------------------------------------------------
  const data = JSON.parse(document.getElementById('sinsid-data').textContent);
  const cols = {};
  const root = document.getElementById('report');
  function el(tag, attrs, text) {
    const e = document.createElement(tag);
    if (attrs) for (const k in attrs) e.setAttribute(k, attrs[k]);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function plotWidth(container) { return Math.max(320, Math.floor(container.clientWidth || 900)); }

  function drawOverlays(u, fig) {
    const ctx = u.ctx, bb = u.bbox;
    ctx.save();
    ctx.beginPath();
    ctx.rect(bb.left, bb.top, bb.width, bb.height);
    ctx.clip();
    if (fig.shade_outages) {
      ctx.fillStyle = 'rgba(214, 39, 40, 0.08)';
      for (const [a, b] of data.outages) {
        const xa = u.valToPos(a, 'x', true), xb = u.valToPos(b, 'x', true);
        ctx.fillRect(xa, bb.top, xb - xa, bb.height);
      }
    }
    for (const h of fig.hlines || []) {
      const y = u.valToPos(h.y, 'y', true);
      ctx.strokeStyle = h.color || '#555';
      ctx.setLineDash([6, 4]);
      ctx.lineWidth = 1;
      ctx.beginPath(); ctx.moveTo(bb.left, y); ctx.lineTo(bb.left + bb.width, y); ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = h.color || '#555';
      ctx.font = (10 * devicePixelRatio) + 'px sans-serif';
      ctx.fillText(h.label, bb.left + 4, y - 3);
    }
    const tick = 8 * devicePixelRatio;
    for (const m of fig.marks || []) {
      const ts = cols[m.t];
      const x0 = u.scales.x.min, x1 = u.scales.x.max;
      ctx.strokeStyle = m.color;
      ctx.lineWidth = 1;
      ctx.beginPath();
      let last = -1;
      for (let i = lowerBound(ts, x0); i < ts.length && ts[i] <= x1; i++) {
        const x = Math.round(u.valToPos(ts[i], 'x', true));
        if (x === last) continue;  // one tick per pixel column
        last = x;
        ctx.moveTo(x, bb.top + bb.height); ctx.lineTo(x, bb.top + bb.height - tick);
      }
      ctx.stroke();
    }
    ctx.restore();
  }

  function seriesOpts(s, fig, ns, k) {
    const o = { label: s.label, stroke: s.color, width: s.width || 1.25, spanGaps: false };
    if (s.dash) o.dash = [5, 4];
    if (s.points) {
      o.paths = () => null;
      o.points = { show: true, size: 3.5, stroke: s.color, fill: s.color };
    } else {
      o.points = { show: false };
    }
    if (s.step) o.paths = uPlot.paths.stepped({ align: 1 });
    if (fig.type === 'bars') {
      o.paths = uPlot.paths.bars({ size: [0.9, 60], align: 0 });
      o.fill = s.color;
      o.points = { show: false };
    }
    return o;
  }

  function makeTimePlot(fig, box) {
    const ns = fig.series.length;
    let xmin = Infinity, xmax = -Infinity;
    for (const s of fig.series) {
      const xs = cols[s.x];
      if (xs.length) { xmin = Math.min(xmin, xs[0]); xmax = Math.max(xmax, xs[xs.length - 1]); }
    }
    if (fig.type === 'bars') { xmin -= 0.6; xmax += 0.6; }
    const offsets = fig.series.map((s, k) => fig.type === 'bars' ? (k - (ns - 1) / 2) * (0.8 / ns) : 0);
    const width = plotWidth(box);
    function build(x0, x1) {
      const buckets = Math.max(50, Math.floor(width));
      return align(fig.series.map((s, k) => {
        const [xo, yo] = decimate(cols[s.x], cols[s.y], x0 - offsets[k], x1 - offsets[k], buckets);
        return [offsets[k] ? xo.map((x) => x + offsets[k]) : xo, yo];
      }));
    }
    let busy = false;
    const ycats = fig.ycats;
    const opts = {
      width, height: fig.height || 260,
      scales: {
        x: { time: false },
        y: fig.ylog ? { distr: 3 } : ycats ? { range: [-0.5, ycats.length - 0.5] } : {},
      },
      axes: [
        { label: fig.xlabel },
        { label: fig.ylabel, size: ycats ? 150 : 70,
          splits: ycats ? () => ycats.map((_, i) => i) : undefined,
          values: ycats ? (u, v) => v.map((i) => ycats[i] || '') : undefined },
      ],
      series: [{ label: fig.xlabel }].concat(fig.series.map((s, k) => seriesOpts(s, fig, ns, k))),
      bands: (fig.bands || []).map((b) => ({ series: [b.hi + 1, b.lo + 1], fill: 'rgba(31, 119, 180, 0.15)' })),
      cursor: fig.type === 'bars' ? { drag: { x: false } } : { sync: { key: 'time' }, drag: { x: true, y: false } },
      hooks: {
        draw: [(u) => drawOverlays(u, fig)],
        setScale: [(u, key) => {
          // Re-decimate for the new x window: full resolution when zoomed in.
          if (key !== 'x' || busy || fig.type === 'bars') return;
          busy = true;
          const a = u.scales.x.min, b = u.scales.x.max;
          u.setData(build(a, b), false);
          u.setScale('x', { min: a, max: b });
          busy = false;
        }],
      },
    };
    if (fig.type !== 'bars') {
      // Double click: back to the whole run (the data of a zoomed view is partial).
      opts.cursor.bind = { dblclick: (u) => () => { u.setScale('x', { min: xmin, max: xmax }); return null; } };
    }
    const u = new uPlot(opts, build(xmin, xmax), box);
    if (fig.type === 'bars') u.setScale('x', { min: xmin, max: xmax });
    return u;
  }

  function makeXyPlot(fig, box) {
    const width = plotWidth(box);
    const height = fig.height || Math.min(640, Math.round(width * 0.6));
    let xmin = Infinity, xmax = -Infinity, ymin = Infinity, ymax = -Infinity;
    // uPlot's faceted (mode 2) lines do not break at nulls: one uPlot series
    // per contiguous piece; the pieces after the first are left out of the legend.
    const d = [null], pieces = [];
    for (const s of fig.series) {
      const xs = cols[s.x], ys = cols[s.y];
      let xo = [], yo = [], first = true;
      const flush = () => {
        if (xo.length) { d.push([xo, yo]); pieces.push({ s, first }); first = false; }
        xo = []; yo = [];
      };
      for (let i = 0; i < xs.length; i++) {
        const x = xs[i], y = ys[i];
        if (x === x && y === y) {
          xo.push(x); yo.push(y);
          if (x < xmin) xmin = x; if (x > xmax) xmax = x; if (y < ymin) ymin = y; if (y > ymax) ymax = y;
        } else if (!s.points) flush();
      }
      flush();
    }
    // Equal metres per pixel on both axes (a path, not a chart).
    function ranges(u) {
      const w = u.bbox.width || width, h = u.bbox.height || height;
      const cx = (xmin + xmax) / 2, cy = (ymin + ymax) / 2;
      const mpp = Math.max((xmax - xmin) / w, (ymax - ymin) / h, 1e-6) * 1.05;
      return [[cx - mpp * w / 2, cx + mpp * w / 2], [cy - mpp * h / 2, cy + mpp * h / 2]];
    }
    const opts = {
      mode: 2, width, height,
      scales: {
        x: { time: false, range: (u, a, b) => (u._zoomed ? [a, b] : ranges(u)[0]) },
        y: { range: (u, a, b) => (u._zoomed ? [a, b] : ranges(u)[1]) },
      },
      axes: [{ label: fig.xlabel }, { label: fig.ylabel, size: 70 }],
      legend: { live: false },
      cursor: { drag: { x: true, y: true, uni: 20 }, points: { show: false } },
      series: [{}].concat(pieces.map(({ s }) => {
        const o = { label: s.label, stroke: s.color, width: s.width || 1.25, facets: [{ scale: 'x', auto: true }, { scale: 'y', auto: true }] };
        if (s.dash) o.dash = [5, 4];
        if (s.points) { o.paths = uPlot.paths.points(); o.points = { show: true, size: 3, stroke: s.color, fill: s.color }; }
        else o.points = { show: false };
        return o;
      })),
      hooks: { setSelect: [(u) => { if (u.select.width > 0) u._zoomed = true; }] },
    };
    opts.cursor.bind = { dblclick: (u) => () => { u._zoomed = false; const r = ranges(u); u.batch(() => { u.setScale('x', { min: r[0][0], max: r[0][1] }); u.setScale('y', { min: r[1][0], max: r[1][1] }); }); return null; } };
    const u = new uPlot(opts, d, box);
    const rows = u.root.querySelectorAll('.u-legend .u-series');
    const off = rows.length - pieces.length;  // a leading x row when the legend has one
    pieces.forEach((p, i) => { if (!p.first && rows[i + off]) rows[i + off].style.display = 'none'; });
    return u;
  }

  function countFinite(a) { let n = 0; for (let i = 0; i < a.length; i++) if (a[i] === a[i]) n++; return n; }

  function renderTable() {
    const t = el('table', { class: 'summary', id: 'summary-table' });
    for (const [k, v] of data.table) {
      const tr = el('tr');
      tr.appendChild(el('th', null, k));
      tr.appendChild(el('td', null, v));
      t.appendChild(tr);
    }
    for (const [f, h] of data.hashes) {
      const tr = el('tr');
      tr.appendChild(el('th', null, 'SHA-256 ' + f));
      tr.appendChild(el('td', { class: 'hash' }, h));
      t.appendChild(tr);
    }
    return t;
  }

  async function decodeAll(names, wide) {
    const decoded = await Promise.all(names.map((k) => decodeColumn(data.columns[k], wide.has(k) || data.columns[k].n < 200000)));
    names.forEach((k, i) => { cols[k] = decoded[i]; });
  }

  function renderFigure(fig, box) {
    for (const s of fig.series) {
      const n = countFinite(cols[s.y]);
      status.series.push({ figure: fig.id, label: s.label, n });
      if (n === 0) fail('empty series: ' + fig.id + ' / ' + s.label);
    }
    const tf = performance.now();
    box.textContent = '';
    (fig.type === 'xy' ? makeXyPlot : makeTimePlot)(fig, box);
    status.figure_ms[fig.id] = Math.round(performance.now() - tf);
    if (!box.querySelector('canvas')) fail('figure without canvas: ' + fig.id);
    status.figures++;
  }

  async function main() {
    const wide = new Set();
    for (const f of data.figures) for (const s of f.series) wide.add(s.x);
    for (const f of data.figures) for (const m of f.marks || []) wide.add(m.t);
    // Two passes: the light columns first (the page is usable after them),
    // then the raw-rate signals (inflating ~10^7 values takes a second or
    // more), whose figures show a placeholder meanwhile.
    const names = Object.keys(data.columns);
    const heavy = new Set(names.filter((k) => data.columns[k].n >= 200000));
    await decodeAll(names.filter((k) => !heavy.has(k)), wide);
    status.decode_ms = Math.round(performance.now() - t0);
    document.getElementById('loading').remove();
    root.appendChild(renderTable());
    const nav = el('nav', { class: 'toc' });
    root.appendChild(nav);
    status.expected = data.figures.length;
    status.omitted = data.omitted.length;
    if (data.omitted.length) {
      const box = el('div', { class: 'omitted', id: 'omitted' });
      box.appendChild(el('h2', null, 'Figures not shown'));
      const ul = el('ul');
      for (const o of data.omitted) ul.appendChild(el('li', null, o.title + ': ' + o.reason));
      box.appendChild(ul);
      root.appendChild(box);
    }
    let group = null;
    const later = [];
    for (const fig of data.figures) {
      if (fig.group !== group) {
        group = fig.group;
        const h = el('h2', { id: 'g-' + group.replace(/\W+/g, '-') }, group);
        root.appendChild(h);
        const a = el('a', { href: '#' + h.id }, group);
        nav.appendChild(a);
      }
      const figure = el('figure', { id: 'fig-' + fig.id, 'data-figure': fig.id });
      figure.appendChild(el('figcaption', null, (fig.paper ? fig.paper + ' (paper). ' : '') + fig.title));
      const box = el('div', { class: 'plot' });
      figure.appendChild(box);
      if (fig.note) figure.appendChild(el('p', { class: 'note' }, fig.note));
      root.appendChild(figure);
      const needs = fig.series.flatMap((s) => [s.x, s.y]).concat((fig.marks || []).map((m) => m.t));
      if (needs.some((k) => heavy.has(k))) {
        box.appendChild(el('p', { class: 'pending' }, 'Decoding the full-rate signal...'));
        later.push([fig, box]);
      } else {
        renderFigure(fig, box);
      }
    }
    const foot = el('footer');
    foot.appendChild(el('p', null, 'Generated by ' + data.footer.tool + ' from ' + data.footer.run_dir + '.'));
    foot.appendChild(el('p', null, 'Charts: uPlot ' + data.footer.uplot_version + ', ' + data.footer.uplot_license +
      ' (https://github.com/leeoniya/uPlot), embedded. Drag to zoom (full resolution when zoomed in), double-click to reset.'));
    root.appendChild(foot);
    status.first_ms = Math.round(performance.now() - t0);
    writeStatus();
    await new Promise((r) => setTimeout(r, 0));  // let the first figures paint
    await decodeAll([...heavy], wide);
    for (const [fig, box] of later) renderFigure(fig, box);
    status.ready_ms = Math.round(performance.now() - t0);
    status.done = true;
    writeStatus();
  }
  main().catch((e) => { fail('render failed: ' + ((e && e.stack) || e)); });
})();
