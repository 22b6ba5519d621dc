// sinsid report front end (docs/report.md). Embedded into the HTML by
// src/report/report.cpp together with uPlot and the run's data. It lays out
// the summary and every figure of data.figures, then decodes a figure's data
// columns and draws it (uPlot for x/y series; canvas for the correlation heat
// map and parameter intervals; tables) when it comes near the viewport. It
// writes a machine-readable status into <pre id="sinsid-status"> for the
// browser test (tests/report/report_browser.sh): figure count, series
// lengths, errors, the time to the first viewport and to the last figure,
// and the state at the last print. Printing (Ctrl+P, the Print button,
// `chromium --headless --print-to-pdf`) draws every figure first: the
// 'beforeprint' handler decodes (synchronous inflate) and draws the ones not
// drawn yet and repaints the others, so the printout has every figure.
(function () {
  'use strict';
  const t0 = performance.now();
  // first_ms: the figures in (and one screen below) the first viewport drawn;
  // ready_ms: every figure drawn (after scrolling, or sinsidRenderAll()).
  const status = { done: false, visible: false, figures: 0, expected: 0, omitted: 0, series: [], errors: [], layout_ms: null, first_ms: null, ready_ms: null, figure_ms: {}, figure_total_ms: {} };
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
    return decodePlanes(await inflate(b64ToBytes(c.z)), c, wide);
  }
  function decodePlanes(p, c, wide) {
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

  // Columns of more than kWorkerMin values decode in a Web Worker built from
  // the functions above (one implementation for both paths), so that
  // scrolling to a raw-rate figure does not freeze the page; the result comes
  // back as a transferred buffer. Without Worker support (or if the worker
  // fails to start) decoding falls back to the main thread.
  const kWorkerMin = 4096;
  let worker = null, workerSeq = 0;
  const workerWaiting = new Map();
  status.decoder = 'main';
  try {
    const src = [b64ToBytes, inflate, decodeColumn, decodePlanes].map(String).join('\n') +
      '\nonmessage = async (e) => { const m = e.data; try { const v = await decodeColumn(m.c, m.wide);' +
      ' postMessage({ id: m.id, v }, [v.buffer]); } catch (err) { postMessage({ id: m.id, error: String(err) }); } };';
    const url = URL.createObjectURL(new Blob([src], { type: 'text/javascript' }));
    worker = new Worker(url);
    worker.onmessage = (e) => {
      const w = workerWaiting.get(e.data.id);
      workerWaiting.delete(e.data.id);
      if (e.data.error) w.reject(new Error(e.data.error)); else w.resolve(e.data.v);
    };
    worker.onerror = (e) => {  // the worker could not start or died: decode the rest here
      e.preventDefault();
      worker = null;
      status.decoder = 'main';
      for (const [, w] of workerWaiting) decodeColumn(w.c, w.wide).then(w.resolve, w.reject);
      workerWaiting.clear();
    };
    status.decoder = 'worker';
  } catch (e) {
    worker = null;
  }
  function decodeColumnAsync(c, wide) {
    if (!worker || c.n < kWorkerMin) return decodeColumn(c, wide);
    return new Promise((resolve, reject) => {
      const id = ++workerSeq;
      workerWaiting.set(id, { resolve, reject, c, wide });
      worker.postMessage({ id, c, wide });
    });
  }

  // ---- Synchronous inflate (printing) ------------------------------------------
  // A 'beforeprint' handler cannot wait for DecompressionStream (async only):
  // the page is laid out for print as soon as the handler returns. So that a
  // printout (Ctrl+P, `chromium --headless --print-to-pdf`) never lacks a
  // figure, the figures not drawn yet are decoded with this zlib (RFC 1950 /
  // 1951) decoder and drawn inside the handler. The Adler-32 of the stream is
  // checked, so a decoder error cannot draw wrong data.
  const kLenBase = [3, 4, 5, 6, 7, 8, 9, 10, 11, 13, 15, 17, 19, 23, 27, 31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258];
  const kLenExtra = [0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0];
  const kDistBase = [1, 2, 3, 4, 5, 7, 9, 13, 17, 25, 33, 49, 65, 97, 129, 193, 257, 385, 513, 769, 1025, 1537, 2049, 3073,
    4097, 6145, 8193, 12289, 16385, 24577];
  const kDistExtra = [0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13];
  const kClOrder = [16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15];
  // Canonical Huffman code of `lens` as a lookup table indexed by the next
  // max bits of the stream (LSB first): entry = symbol << 4 | code length.
  function huffTable(lens, table) {
    let max = 0;
    const cnt = new Uint16Array(16), next = new Uint16Array(16);
    for (let i = 0; i < lens.length; i++) { cnt[lens[i]]++; if (lens[i] > max) max = lens[i]; }
    cnt[0] = 0;
    for (let b = 1, code = 0; b <= 15; b++) { code = (code + cnt[b - 1]) << 1; next[b] = code; }
    const size = 1 << max;
    table.fill(0, 0, size);
    for (let sym = 0; sym < lens.length; sym++) {
      const l = lens[sym];
      if (!l) continue;
      let c = next[l]++, r = 0;
      for (let i = 0; i < l; i++) { r = (r << 1) | (c & 1); c >>= 1; }
      for (let i = r; i < size; i += 1 << l) table[i] = (sym << 4) | l;
    }
    return max;
  }
  function inflateSync(src, sizeHint) {
    const bad = (what) => { throw new Error('inflate: ' + what); };
    if (src.length < 6 || (src[0] & 15) !== 8 || ((src[0] << 8) | src[1]) % 31 !== 0 || (src[1] & 32)) bad('not a zlib stream');
    let pos = 2, buf = 0, cnt = 0, n = 0;
    let out = new Uint8Array(Math.max(1024, sizeHint || src.length * 4));
    const grow = (k) => { let m = out.length * 2; while (m < n + k) m *= 2; const o = new Uint8Array(m); o.set(out.subarray(0, n)); out = o; };
    const bits = (k) => {
      while (cnt < k) { if (pos >= src.length) bad('truncated stream'); buf |= src[pos++] << cnt; cnt += 8; }
      const v = buf & ((1 << k) - 1);
      buf >>>= k; cnt -= k;
      return v;
    };
    const sym = (table, max) => {
      while (cnt < max && pos < src.length) { buf |= src[pos++] << cnt; cnt += 8; }
      const e = table[buf & ((1 << max) - 1)], l = e & 15;
      if (l === 0 || l > cnt) bad('invalid code');
      buf >>>= l; cnt -= l;
      return e >> 4;
    };
    const lt = new Int32Array(1 << 15), dt = new Int32Array(1 << 15), ct = new Int32Array(1 << 7);
    const lens = new Uint8Array(320);
    let last = 0;
    while (!last) {
      last = bits(1);
      const type = bits(2);
      if (type === 0) {  // stored
        buf >>>= cnt & 7; cnt -= cnt & 7;
        const len = bits(16), nlen = bits(16);
        if ((len ^ 0xFFFF) !== nlen) bad('stored block length');
        if (pos + len > src.length) bad('truncated stream');
        if (n + len > out.length) grow(len);
        out.set(src.subarray(pos, pos + len), n);
        n += len; pos += len;
        continue;
      }
      let lmax, dmax;
      if (type === 1) {  // fixed codes
        const l = new Uint8Array(288);
        l.fill(8, 0, 144); l.fill(9, 144, 256); l.fill(7, 256, 280); l.fill(8, 280, 288);
        lmax = huffTable(l, lt);
        dmax = huffTable(new Uint8Array(30).fill(5), dt);
      } else if (type === 2) {  // dynamic codes
        const nlit = bits(5) + 257, ndist = bits(5) + 1, ncl = bits(4) + 4;
        if (nlit > 286 || ndist > 30) bad('too many codes');
        const cl = new Uint8Array(19);
        for (let i = 0; i < ncl; i++) cl[kClOrder[i]] = bits(3);
        const cmax = huffTable(cl, ct);
        let i = 0;
        while (i < nlit + ndist) {
          const c = sym(ct, cmax);
          if (c < 16) { lens[i++] = c; continue; }
          let v = 0, r;
          if (c === 16) { if (i === 0) bad('repeat without a length'); v = lens[i - 1]; r = 3 + bits(2); }
          else if (c === 17) r = 3 + bits(3);
          else r = 11 + bits(7);
          if (i + r > nlit + ndist) bad('code lengths overflow');
          while (r--) lens[i++] = v;
        }
        if (!lens[256]) bad('no end-of-block code');
        lmax = huffTable(lens.subarray(0, nlit), lt);
        dmax = huffTable(lens.subarray(nlit, nlit + ndist), dt);
      } else {
        bad('invalid block type');
      }
      for (;;) {
        let s = sym(lt, lmax);
        if (s < 256) { if (n >= out.length) grow(1); out[n++] = s; continue; }
        if (s === 256) break;
        s -= 257;
        if (s >= 29) bad('invalid length code');
        const len = kLenBase[s] + bits(kLenExtra[s]);
        const d = sym(dt, dmax);
        if (d >= 30) bad('invalid distance code');
        const dist = kDistBase[d] + bits(kDistExtra[d]);
        if (dist > n) bad('distance too far back');
        if (n + len > out.length) grow(len);
        for (let k = 0; k < len; k++, n++) out[n] = out[n - dist];
      }
    }
    // Adler-32 trailer (big endian), right after the last block's final byte.
    buf >>>= cnt & 7; cnt -= cnt & 7;
    const t = pos - (cnt >> 3);
    if (t + 4 > src.length) bad('truncated stream');
    const want = ((src[t] << 24) | (src[t + 1] << 16) | (src[t + 2] << 8) | src[t + 3]) >>> 0;
    let a = 1, b = 0;
    for (let i = 0; i < n;) {
      const end = Math.min(n, i + 5552);
      for (; i < end; i++) { a += out[i]; b += a; }
      a %= 65521; b %= 65521;
    }
    if ((((b << 16) | a) >>> 0) !== want) bad('Adler-32 mismatch');
    return n === out.length ? out : out.subarray(0, n);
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
        x: fig.xlog ? { time: false, distr: 3 } : { time: false },
        y: fig.ylog ? { distr: 3 } : ycats ? { range: [-0.5, ycats.length - 0.5] } : {},
      },
      axes: [
        // Bars: one tick per category (outage 1, 2, ...), no fractional ticks.
        fig.type === 'bars' ? { label: fig.xlabel, splits: (u) => Array.from(cols[fig.series[0].x]), values: (u, v) => v.map(String) }
          : { label: fig.xlabel },
        { label: fig.ylabel, size: ycats ? 150 : 70,
          splits: ycats ? () => ycats.map((_, i) => i) : undefined,
          values: ycats ? (u, v) => v.map((i) => ycats[i] || '') : undefined },
      ],
      series: [{ label: fig.xlabel }].concat(fig.series.map((s, k) => seriesOpts(s, fig, ns, k))),
      bands: (fig.bands || []).map((b) => ({ series: [b.hi + 1, b.lo + 1], fill: 'rgba(31, 119, 180, 0.15)' })),
      cursor: fig.type === 'bars' ? { drag: { x: false } } : { sync: { key: fig.sync || 'time' }, drag: { x: true, y: false } },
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

  function renderSummary() {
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

  // ---- Column decoding on demand (each column once, shared by figures) --------
  const wide = new Set();
  for (const f of data.figures) for (const s of f.series) if (s.x) wide.add(s.x);
  for (const f of data.figures) for (const m of f.marks || []) wide.add(m.t);
  const decoding = {};
  function column(name) {
    if (!decoding[name]) {
      const c = data.columns[name];
      if (!c) throw new Error('column missing from the data: ' + name);
      // x columns (and small ones) in double precision: time stamps need it.
      decoding[name] = decodeColumnAsync(c, wide.has(name) || c.n < 200000).then((v) => {
        if (!cols[name]) cols[name] = v;  // unless printing decoded it meanwhile (same values)
        return cols[name];
      });
    }
    return decoding[name];
  }
  // The same, synchronously (printing: see inflateSync).
  function columnSync(name) {
    if (cols[name]) return cols[name];
    const c = data.columns[name];
    if (!c) throw new Error('column missing from the data: ' + name);
    cols[name] = decodePlanes(inflateSync(b64ToBytes(c.z), c.n * c.b), c, wide.has(name) || c.n < 200000);
    return cols[name];
  }
  function columnsOf(fig) {
    const names = [];
    for (const s of fig.series) { if (s.x) names.push(s.x); if (s.y) names.push(s.y); }
    for (const m of fig.marks || []) names.push(m.t);
    return [...new Set(names)];
  }

  // ---- Tables, parameter intervals, heat map (no x/y series: not uPlot) -------
  function makeTable(fig, box) {
    const t = el('table', { class: 'data' });
    const thead = el('thead'), hr = el('tr');
    for (const h of fig.header) hr.appendChild(el('th', null, h));
    thead.appendChild(hr);
    t.appendChild(thead);
    const tb = el('tbody');
    for (const row of fig.rows) {
      const tr = el('tr');
      for (const v of row) tr.appendChild(el('td', null, String(v)));
      tb.appendChild(tr);
    }
    t.appendChild(tb);
    box.appendChild(t);
  }

  function fmt(v, d) { return (v === null || v === undefined || v !== v) ? '-' : Number(v).toPrecision(d || 5).replace(/\.?0+(e|$)/, '$1'); }

  // One row per parameter, each with its own scale: factory tick, estimate
  // +-1 sigma (blue: updated, grey: held), prior +-1 sigma band.
  function makeParams(fig, box) {
    const t = el('table', { class: 'data params' });
    const hr = el('tr');
    for (const h of ['parameter', 'unit', 'factory', 'field value', 'estimate +- sigma', 'prior +- sigma', 'status', 'interval'])
      hr.appendChild(el('th', null, h));
    const thead = el('thead'); thead.appendChild(hr); t.appendChild(thead);
    const tb = el('tbody');
    const W = 300, H = 26, dpr = window.devicePixelRatio || 1;
    for (const p of fig.rows) {
      const tr = el('tr', { class: p.updated ? 'updated' : 'held' });
      const sig = typeof p.sigma === 'number' ? p.sigma : null;
      tr.appendChild(el('td', { class: 'name' }, p.name));
      tr.appendChild(el('td', null, p.unit));
      tr.appendChild(el('td', null, fmt(p.factory)));
      tr.appendChild(el('td', null, fmt(p.value)));
      tr.appendChild(el('td', null, fmt(p.estimate) + (sig !== null ? ' +- ' + fmt(sig, 3) : ' (sigma undetermined)')));
      tr.appendChild(el('td', null, p.prior ? fmt(p.prior.value) + ' +- ' + fmt(p.prior.sigma, 3) + ' (' + p.prior.source + ')' : '-'));
      tr.appendChild(el('td', null, p.updated ? 'updated' : 'held'));
      const td = el('td');
      const cv = el('canvas', { width: W * dpr, height: H * dpr });
      cv.style.width = W + 'px'; cv.style.height = H + 'px';
      td.appendChild(cv);
      tr.appendChild(td);
      tb.appendChild(tr);
      const vals = [p.factory, p.estimate];
      if (sig !== null && isFinite(sig)) vals.push(p.estimate - sig, p.estimate + sig);
      if (p.prior) vals.push(p.prior.value - p.prior.sigma, p.prior.value + p.prior.sigma);
      let lo = Math.min(...vals), hi = Math.max(...vals);
      if (!(hi > lo)) { const d = Math.abs(lo) * 0.1 || 1; lo -= d; hi += d; }
      const pad = (hi - lo) * 0.08; lo -= pad; hi += pad;
      // Drawn again when printing (a canvas drawn then is printed as vectors).
      const paint = () => {
        const ctx = cv.getContext('2d');
        ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
        ctx.clearRect(0, 0, W, H);
        const X = (v) => 4 + (W - 8) * (v - lo) / (hi - lo), ym = H / 2;
        ctx.strokeStyle = '#bbb'; ctx.lineWidth = 1;
        ctx.beginPath(); ctx.moveTo(4, ym); ctx.lineTo(W - 4, ym); ctx.stroke();
        if (p.prior) {
          ctx.fillStyle = 'rgba(255, 127, 14, 0.3)';
          ctx.fillRect(X(p.prior.value - p.prior.sigma), ym - 6, X(p.prior.value + p.prior.sigma) - X(p.prior.value - p.prior.sigma), 12);
        }
        const c = p.updated ? '#1f77b4' : '#999';
        ctx.strokeStyle = c; ctx.lineWidth = 2;
        if (sig !== null && isFinite(sig)) {
          ctx.beginPath(); ctx.moveTo(X(p.estimate - sig), ym); ctx.lineTo(X(p.estimate + sig), ym);
          ctx.moveTo(X(p.estimate - sig), ym - 4); ctx.lineTo(X(p.estimate - sig), ym + 4);
          ctx.moveTo(X(p.estimate + sig), ym - 4); ctx.lineTo(X(p.estimate + sig), ym + 4);
          ctx.stroke();
        }
        ctx.fillStyle = c;
        ctx.beginPath(); ctx.arc(X(p.estimate), ym, 4, 0, 2 * Math.PI); ctx.fill();
        ctx.strokeStyle = '#000'; ctx.lineWidth = 2;
        ctx.beginPath(); ctx.moveTo(X(p.factory), ym - 9); ctx.lineTo(X(p.factory), ym + 9); ctx.stroke();
        ctx.fillStyle = '#777'; ctx.font = '9px sans-serif';
        ctx.textAlign = 'left'; ctx.fillText(fmt(lo, 3), 2, H - 1);
        ctx.textAlign = 'right'; ctx.fillText(fmt(hi, 3), W - 2, H - 1);
      };
      paint();
      repaints.push(paint);
    }
    t.appendChild(tb);
    box.appendChild(t);
  }

  // Diverging colour scale for rho in [-1, 1]: blue - white - red.
  function rhoColor(v) {
    const a = [33, 102, 172], w = [247, 247, 247], b = [178, 24, 43];
    const t = Math.max(-1, Math.min(1, v)), e = t < 0 ? a : b, f = Math.abs(t);
    const c = w.map((x, i) => Math.round(x + (e[i] - x) * f));
    return 'rgb(' + c.join(',') + ')';
  }
  function makeHeatmap(fig, box) {
    const names = fig.names, M = fig.matrix, n = names.length;
    const dpr = window.devicePixelRatio || 1;
    const cell = Math.max(16, Math.min(56, Math.floor(560 / n)));
    const probe = document.createElement('canvas').getContext('2d');
    probe.font = '12px sans-serif';
    const labelW = Math.ceil(Math.max(...names.map((s, i) => probe.measureText((i + 1) + '  ' + s).width))) + 10;
    const top = 22, legendW = 70;
    const W = labelW + n * cell + legendW, H = top + n * cell + 8;
    const cv = el('canvas', { width: W * dpr, height: H * dpr, class: 'heatmap' });
    cv.style.width = W + 'px'; cv.style.height = H + 'px';
    box.appendChild(cv);
    const info = el('p', { class: 'note heatinfo' }, 'Move the pointer over a cell.');
    box.appendChild(info);
    const paint = () => {  // again when printing, as vectors
      const ctx = cv.getContext('2d');
      ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
      ctx.clearRect(0, 0, W, H);
      ctx.font = '12px sans-serif'; ctx.textBaseline = 'middle';
      for (let i = 0; i < n; i++) {
        ctx.fillStyle = '#222'; ctx.textAlign = 'right';
        ctx.fillText((i + 1) + '  ' + names[i], labelW - 6, top + i * cell + cell / 2);
        ctx.textAlign = 'center';
        ctx.fillText(String(i + 1), labelW + i * cell + cell / 2, top / 2);
        for (let k = 0; k < n; k++) {
          const v = M[i][k], x = labelW + k * cell, y = top + i * cell;
          ctx.fillStyle = typeof v === 'number' ? rhoColor(v) : '#ddd';
          ctx.fillRect(x, y, cell - 1, cell - 1);
          if (cell >= 30 && typeof v === 'number') {
            ctx.fillStyle = Math.abs(v) > 0.6 ? '#fff' : '#222';
            ctx.font = '11px sans-serif';
            ctx.fillText(v.toFixed(2), x + cell / 2, y + cell / 2);
            ctx.font = '12px sans-serif';
          }
        }
      }
      // Colour legend.
      const lx = labelW + n * cell + 16, lh = Math.min(n * cell, 200);
      for (let j = 0; j < lh; j++) { ctx.fillStyle = rhoColor(1 - 2 * j / (lh - 1)); ctx.fillRect(lx, top + j, 14, 1); }
      ctx.fillStyle = '#222'; ctx.textAlign = 'left'; ctx.font = '11px sans-serif';
      ctx.fillText('+1', lx + 18, top + 4); ctx.fillText('0', lx + 18, top + lh / 2); ctx.fillText('-1', lx + 18, top + lh - 4);
    };
    paint();
    repaints.push(paint);
    cv.addEventListener('mousemove', (e) => {
      const r = cv.getBoundingClientRect();
      const k = Math.floor((e.clientX - r.left - labelW) / cell), i = Math.floor((e.clientY - r.top - top) / cell);
      if (i >= 0 && i < n && k >= 0 && k < n) {
        const v = M[i][k];
        info.textContent = 'rho(' + names[i] + ', ' + names[k] + ') = ' + (typeof v === 'number' ? v.toFixed(4) : 'undetermined');
      }
    });
  }

  // Repaint functions of the drawn canvases: printing draws them again, since
  // Chromium prints a canvas drawn during 'beforeprint' as vectors (sharp at any
  // zoom) and one drawn before as a screen-resolution image.
  const repaints = [];
  const builders = { xy: makeXyPlot, time: makeTimePlot, bars: makeTimePlot, table: makeTable, params: makeParams, heatmap: makeHeatmap };
  function renderFigure(fig, box) {
    const tabular = !fig.series.some((s) => s.y);
    for (const s of fig.series) {
      const n = tabular ? (s.n || 0) : countFinite(cols[s.y]);
      status.series.push({ figure: fig.id, label: s.label, n });
      if (n === 0) fail('empty series: ' + fig.id + ' / ' + s.label);
    }
    const tf = performance.now();
    box.textContent = '';
    box.style.minHeight = '';
    const make = builders[fig.type];
    if (!make) throw new Error('unknown figure type ' + fig.type + ' (' + fig.id + ')');
    const made = make(fig, box);
    if (made && typeof made.redraw === 'function') repaints.push(() => made.redraw());  // uPlot
    status.figure_ms[fig.id] = Math.round(performance.now() - tf);
    if (!box.querySelector('canvas') && !box.querySelector('table tbody tr')) fail('figure without content: ' + fig.id);
    status.figures++;
  }

  // ---- Lazy rendering: a figure's columns are decoded and the figure drawn
  // when it comes near the viewport (IntersectionObserver), one at a time in
  // page order, so opening the report costs only what is on screen; the
  // raw-rate signals (10^6-10^7 values each) are decoded when scrolled to.
  const queue = [], queued = new Set();
  let running = false, rendered = 0, firstBatch = null;
  const allDone = [];
  function enqueue(item) {
    if (item.drawn || queued.has(item.fig.id)) return;
    queued.add(item.fig.id);
    queue.push(item);
    queue.sort((a, b) => a.order - b.order);
    pump();
  }
  // Draws one figure (its columns decoded) and does the bookkeeping; each
  // figure once, whichever path (lazy queue or printing) gets there first.
  // err: its columns could not be decoded (recorded, the placeholder stays).
  function draw(item, t, err) {
    if (item.drawn) return;
    item.drawn = true;
    try {
      if (err) throw err;
      renderFigure(item.fig, item.box);
      status.figure_total_ms[item.fig.id] = Math.round(performance.now() - t);  // decode + draw
    } catch (e) {
      fail('figure ' + item.fig.id + ' failed: ' + ((e && e.stack) || e));
    }
    rendered++;
    writeStatus();
    if (firstBatch && firstBatch.has(item.fig.id)) {
      firstBatch.delete(item.fig.id);
      if (firstBatch.size === 0) { status.first_ms = Math.round(performance.now() - t0); status.visible = true; writeStatus(); }
    }
    if (rendered === data.figures.length) {
      status.ready_ms = Math.round(performance.now() - t0);
      status.done = true;
      writeStatus();
      allDone.splice(0).forEach((r) => r());
    }
  }
  async function pump() {
    if (running) return;
    running = true;
    try {
      while (queue.length) {
        const item = queue.shift();
        if (item.drawn) continue;
        const tq = performance.now();
        let err = null;
        try {
          await Promise.all(columnsOf(item.fig).map(column));
        } catch (e) {
          err = e;
        }
        draw(item, tq, err);
        await new Promise((r) => setTimeout(r, 0));  // let it paint
      }
    } finally {
      running = false;
    }
  }
  let items = [];
  // Render everything (the browser test, the Print button): resolves when all are drawn.
  window.sinsidRenderAll = function () {
    return new Promise((resolve) => {
      if (rendered === data.figures.length) { resolve(); return; }
      allDone.push(resolve);
      // Start every column's inflate at once (the streams overlap), then draw in page order.
      for (const it of items) if (!it.drawn) columnsOf(it.fig).forEach(column);
      items.forEach(enqueue);
    });
  };

  // ---- Printing -----------------------------------------------------------------
  // 'beforeprint' (Ctrl+P, window.print(), and Page.printToPDF, i.e. also
  // `chromium --headless --print-to-pdf`) cannot wait for async work: every
  // figure not drawn yet is decoded (inflateSync) and drawn synchronously in
  // the handler, so the printout has every figure. A figure that still has no
  // content (an error) is named in a banner at the top of the printout.
  // status.print records the state at print time for the browser test.
  let printButton = null, printBanner = null;
  function prepareForPrint(how) {
    if (!items.length && data.figures.length) return;  // not laid out (an error is reported already)
    const tp = performance.now(), before = rendered;
    const drawnBefore = repaints.slice();
    for (const it of items) {
      if (it.drawn) continue;
      const t = performance.now();
      let err = null;
      try {
        columnsOf(it.fig).forEach(columnSync);
      } catch (e) {
        err = e;
      }
      draw(it, t, err);
    }
    for (const paint of drawnBefore) {
      try { paint(); } catch (e) { fail('repaint for print failed: ' + ((e && e.stack) || e)); }
    }
    const missing = items.filter((it) => !it.box.querySelector('canvas') && !it.box.querySelector('table tbody tr'));
    const pending = root.querySelectorAll('p.pending').length;
    if (printBanner) { printBanner.remove(); printBanner = null; }
    if (missing.length || pending) {
      printBanner = el('div', { class: 'print-warning' }, 'Incomplete printout: ' + missing.length + ' of ' + items.length +
        ' figures could not be drawn (' + missing.map((it) => it.fig.id).join(', ') + '). Open the report in a browser to see them.');
      const h1 = root.querySelector('h1');
      root.insertBefore(printBanner, h1 ? h1.nextSibling : root.firstChild);
    }
    status.print = {
      count: ((status.print && status.print.count) || 0) + 1, how, drawn_before: before, drawn_for_print: rendered - before,
      sync_ms: Math.round(performance.now() - tp), figures: items.length, without_content: missing.map((it) => it.fig.id),
      pending,
    };
    writeStatus();
  }
  window.addEventListener('beforeprint', () => {
    try { prepareForPrint('beforeprint'); } catch (e) { fail('print failed: ' + ((e && e.stack) || e)); }
  });
  // Browsers without 'beforeprint' (old Safari) still switch the print media query.
  if (!('onbeforeprint' in window) && window.matchMedia) {
    const mq = window.matchMedia('print');
    const onPrint = (e) => { if (e.matches) prepareForPrint('media'); };
    if (mq.addEventListener) mq.addEventListener('change', onPrint); else if (mq.addListener) mq.addListener(onPrint);
  }

  function main() {
    document.getElementById('loading').remove();
    // Print: draws every figure first (off the main thread, the page stays
    // responsive), then opens the browser's print dialog.
    const tools = el('div', { class: 'tools' });
    printButton = el('button', { type: 'button', id: 'print-button', title: 'Draw every figure, then print (or save as PDF)' }, 'Print / PDF');
    printButton.addEventListener('click', async () => {
      printButton.disabled = true;
      printButton.textContent = 'Drawing every figure...';
      try { await window.sinsidRenderAll(); } finally { printButton.textContent = 'Print / PDF'; printButton.disabled = false; }
      window.print();
    });
    tools.appendChild(printButton);
    root.insertBefore(tools, root.firstChild);
    root.appendChild(renderSummary());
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
    data.figures.forEach((fig, order) => {
      if (fig.group !== group) {
        group = fig.group;
        const h = el('h2', { id: 'g-' + group.replace(/\W+/g, '-') }, group);
        root.appendChild(h);
        nav.appendChild(el('a', { href: '#' + h.id }, group));
      }
      const figure = el('figure', { id: 'fig-' + fig.id, 'data-figure': fig.id });
      figure.appendChild(el('figcaption', null, (fig.paper ? fig.paper + ' (paper). ' : '') + fig.title));
      const box = el('div', { class: 'plot' });
      // Reserve the figure's height so that the layout does not jump.
      const w = plotWidth(root);
      const h = fig.type === 'xy' ? (fig.height || Math.min(640, Math.round(w * 0.6))) :
        fig.type === 'table' || fig.type === 'params' ? 28 * (fig.rows.length + 1) :
        fig.type === 'heatmap' ? 22 + fig.names.length * Math.max(16, Math.min(56, Math.floor(560 / fig.names.length))) + 30 :
        (fig.height || 260);
      box.style.minHeight = (h + 40) + 'px';
      const heavy = columnsOf(fig).some((k) => data.columns[k] && data.columns[k].n >= 200000);
      box.appendChild(el('p', { class: 'pending' }, heavy ? 'Decoding the full-rate signal...' : 'Drawing...'));
      figure.appendChild(box);
      if (fig.note) figure.appendChild(el('p', { class: 'note' }, fig.note));
      root.appendChild(figure);
      items.push({ fig, box, order, figure });
    });
    const foot = el('footer');
    foot.appendChild(el('p', null, 'Generated by ' + data.footer.tool + ' from ' + data.footer.run_dir + '.'));
    foot.appendChild(el('p', null, 'Charts: uPlot ' + data.footer.uplot_version + ', ' + data.footer.uplot_license +
      ' (https://github.com/leeoniya/uPlot), embedded. Drag to zoom (full resolution when zoomed in), double-click to reset. ' +
      'Figures are decoded and drawn when they scroll into view.'));
    root.appendChild(foot);
    status.layout_ms = Math.round(performance.now() - t0);
    writeStatus();
    const byFigure = new Map(items.map((it) => [it.figure, it]));
    // Prefetch one viewport height ahead so that scrolling finds them drawn.
    const io = new IntersectionObserver((entries) => {
      const now = [];
      for (const e of entries) {
        if (!e.isIntersecting) continue;
        io.unobserve(e.target);
        now.push(byFigure.get(e.target));
      }
      if (firstBatch === null) {
        firstBatch = new Set(now.map((it) => it.fig.id));
        if (firstBatch.size === 0) { status.first_ms = Math.round(performance.now() - t0); status.visible = true; writeStatus(); }
      }
      now.forEach(enqueue);
    }, { rootMargin: '100% 0px 100% 0px' });
    items.forEach((it) => io.observe(it.figure));
    if (!data.figures.length) { status.first_ms = status.ready_ms = Math.round(performance.now() - t0); status.done = status.visible = true; writeStatus(); }
  }
  try { main(); } catch (e) { fail('render failed: ' + ((e && e.stack) || e)); }
})();
