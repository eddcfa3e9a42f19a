// The e–log σ′ plot, drawn as SVG by hand: log stress axis with decade ticks, loading and
// unloading branches, and the Cc / Cs fit lines over their stress ranges.

const NS = "http://www.w3.org/2000/svg";

function el(name, attrs = {}, text) {
  const node = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, String(v));
  if (text !== undefined) node.textContent = text;
  return node;
}

/** Ticks at 1, 2, 5 × 10^k covering [lo, hi], about `target` of them. */
export function niceTicks(lo, hi, target = 6) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / target;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
    out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  }
  return out;
}

/**
 * A log axis over the data [lo, hi] (kPa, > 0) with a little room either side: its ends, the
 * decades (10^k) inside it and the minor ticks (2..9 × 10^k). The axis always spans at least one
 * decade, so it has at least one labelled decade tick.
 */
export function logTicks(lo, hi) {
  let a = lo / 1.3;
  let b = hi * 1.3;
  if (Math.log10(b) - Math.log10(a) < 1) {
    const mid = (Math.log10(a) + Math.log10(b)) / 2;
    a = 10 ** (mid - 0.5);
    b = 10 ** (mid + 0.5);
  }
  const major = [];
  const minor = [];
  for (let k = Math.floor(Math.log10(a)); k <= Math.ceil(Math.log10(b)); k++) {
    const d = 10 ** k;
    if (d >= a * (1 - 1e-9) && d <= b * (1 + 1e-9)) major.push(d);
    for (let m = 2; m <= 9; m++) if (m * d >= a && m * d <= b) minor.push(m * d);
  }
  return { major, minor, lo: a, hi: b };
}

function fmtStress(v) {
  if (v >= 10000) return Math.round(v).toLocaleString("en-US");
  if (v >= 1) return String(Math.round(v));
  return String(Number(v.toPrecision(2)));
}

function decimals(step) {
  return Math.max(0, Math.min(6, -Math.floor(Math.log10(step) + 1e-9)));
}

/**
 * The fitted line e = a − C·log10 σ: C is the reported index, a the least-squares intercept
 * over the points the fit used (those of its branch inside its stress range).
 */
export function fitLine(fit, points) {
  if (!fit || !points.length) return null;
  const inRange = points.filter(
    (p) => p.stress_kpa >= fit.from_kpa * (1 - 1e-9) && p.stress_kpa <= fit.to_kpa * (1 + 1e-9),
  );
  if (!inRange.length) return null;
  const a =
    inRange.reduce((s, p) => s + p.void_ratio + fit.value * Math.log10(p.stress_kpa), 0) /
    inRange.length;
  const at = (s) => a - fit.value * Math.log10(s);
  return { x0: fit.from_kpa, x1: fit.to_kpa, y0: at(fit.from_kpa), y1: at(fit.to_kpa) };
}

/** Draw `result` (a JobResult) into `container`; returns the SVG element. */
export function renderPlot(container, result) {
  container.replaceChildren();
  const curve = (result && result.curve) || [];
  const pts = curve.filter((p) => p.stress_kpa > 0 && Number.isFinite(p.void_ratio));
  if (!pts.length) {
    const p = document.createElement("p");
    p.className = "note";
    p.textContent = "No stage to plot.";
    container.append(p);
    return null;
  }
  const loading = pts.filter((p) => p.branch !== "unloading");
  const unloading = pts.filter((p) => p.branch === "unloading");

  const width = Math.max(300, Math.round(container.clientWidth || 640));
  const height = Math.round(Math.min(460, Math.max(260, width * 0.6)));
  const narrow = width < 480;
  const fits = [
    { key: "cc", label: "Cc", fit: result.cc, line: fitLine(result.cc, loading) },
    {
      key: "cs",
      label: "Cs",
      fit: result.cs,
      line: fitLine(result.cs, loading.length ? [loading[loading.length - 1], ...unloading] : unloading),
    },
  ].filter((f) => f.line);

  const es = pts.map((p) => p.void_ratio);
  for (const f of fits) es.push(f.line.y0, f.line.y1);
  let eMin = Math.min(...es);
  let eMax = Math.max(...es);
  if (eMax - eMin < 1e-6) {
    eMin -= 0.05 * Math.max(1, Math.abs(eMin));
    eMax += 0.05 * Math.max(1, Math.abs(eMax));
  }
  const pad = (eMax - eMin) * 0.06;
  eMin -= pad;
  eMax += pad;
  const yTicks = niceTicks(eMin, eMax, narrow ? 4 : 6);
  const yStep = yTicks.length > 1 ? yTicks[1] - yTicks[0] : 1;
  const dec = decimals(yStep);
  const yLabels = yTicks.map((e) => e.toFixed(dec));
  const labelWidth = Math.max(...yLabels.map((t) => t.length)) * 7.2;
  const m = { left: Math.round(labelWidth + 34), right: 14, top: 34, bottom: 48 };
  const iw0 = width - m.left - m.right;
  // Legend entries laid out in rows above the plotting area.
  const legendNames = ["loading", "unloading"];
  if (result.cc) legendNames.push("Cc fit");
  if (result.cs) legendNames.push("Cs fit");
  const legendPos = [];
  {
    let lx = 0;
    let row = 0;
    for (const name of legendNames) {
      const w = 22 + name.length * 7 + (narrow ? 12 : 18);
      if (lx > 0 && lx + w > iw0) {
        lx = 0;
        row += 1;
      }
      legendPos.push([lx, row * 18]);
      lx += w;
    }
    m.top += (legendPos.length ? legendPos[legendPos.length - 1][1] : 0);
  }
  const iw = iw0;
  const ih = height - m.top - m.bottom;

  const sMin = Math.min(...pts.map((p) => p.stress_kpa));
  const sMax = Math.max(...pts.map((p) => p.stress_kpa));
  const lt = logTicks(sMin, sMax);
  const lx0 = Math.log10(lt.lo);
  const lx1 = Math.log10(lt.hi);
  const x = (s) => m.left + ((Math.log10(s) - lx0) / (lx1 - lx0)) * iw;

  const y = (e) => m.top + ((eMax - e) / (eMax - eMin)) * ih;

  const svg = el("svg", {
    width,
    height,
    viewBox: `0 0 ${width} ${height}`,
    role: "img",
    "aria-labelledby": "plot-title plot-desc",
    class: "elog",
  });
  svg.append(el("title", { id: "plot-title" }, "e–log σ′ curve"));
  const desc = [
    `${loading.length} loading and ${unloading.length} unloading stages from ${fmtStress(sMin)} to ${fmtStress(sMax)} kPa.`,
  ];
  for (const f of fits) desc.push(`${f.label} = ${f.fit.value.toFixed(3)}.`);
  svg.append(el("desc", { id: "plot-desc" }, desc.join(" ")));

  // Grid and axes.
  const grid = el("g", { class: "grid" });
  for (const s of lt.major) grid.append(el("line", { x1: x(s), x2: x(s), y1: m.top, y2: m.top + ih }));
  for (const e of yTicks) grid.append(el("line", { x1: m.left, x2: m.left + iw, y1: y(e), y2: y(e) }));
  svg.append(grid);

  const axes = el("g", { class: "axis" });
  axes.append(el("rect", { x: m.left, y: m.top, width: iw, height: ih, class: "frame" }));
  for (const s of lt.major) {
    axes.append(el("line", { x1: x(s), x2: x(s), y1: m.top + ih, y2: m.top + ih + 6, class: "tick major" }));
    axes.append(
      el("text", { x: x(s), y: m.top + ih + 20, "text-anchor": "middle", class: "tick-label x-decade" }, fmtStress(s)),
    );
  }
  for (const s of lt.minor) {
    axes.append(el("line", { x1: x(s), x2: x(s), y1: m.top + ih, y2: m.top + ih + 3, class: "tick minor" }));
  }
  for (const e of yTicks) {
    axes.append(el("line", { x1: m.left - 5, x2: m.left, y1: y(e), y2: y(e), class: "tick major" }));
    axes.append(
      el("text", { x: m.left - 8, y: y(e) + 4, "text-anchor": "end", class: "tick-label" }, e.toFixed(dec)),
    );
  }
  axes.append(
    el(
      "text",
      { x: m.left + iw / 2, y: height - 8, "text-anchor": "middle", class: "axis-label" },
      "vertical effective stress σ′ (kPa, log scale)",
    ),
  );
  axes.append(
    el(
      "text",
      {
        x: 0,
        y: 0,
        transform: `translate(14 ${m.top + ih / 2}) rotate(-90)`,
        "text-anchor": "middle",
        class: "axis-label",
      },
      "void ratio e",
    ),
  );
  svg.append(axes);

  // Clip the data to the plotting area.
  const clipId = `clip-${Math.random().toString(36).slice(2)}`;
  const defs = el("defs");
  const clip = el("clipPath", { id: clipId });
  clip.append(el("rect", { x: m.left, y: m.top, width: iw, height: ih }));
  defs.append(clip);
  svg.append(defs);
  const data = el("g", { "clip-path": `url(#${clipId})` });

  // Fit lines, under the data.
  for (const f of fits) {
    data.append(
      el("line", {
        x1: x(f.line.x0),
        y1: y(f.line.y0),
        x2: x(f.line.x1),
        y2: y(f.line.y1),
        class: `fit fit-${f.key}`,
      }),
    );
  }

  const path = (list) => list.map((p, i) => `${i ? "L" : "M"}${x(p.stress_kpa).toFixed(1)},${y(p.void_ratio).toFixed(1)}`).join(" ");
  if (loading.length > 1) data.append(el("path", { d: path(loading), class: "branch branch-loading" }));
  if (unloading.length) {
    const u = loading.length ? [loading[loading.length - 1], ...unloading] : unloading;
    if (u.length > 1) data.append(el("path", { d: path(u), class: "branch branch-unloading" }));
  }
  svg.append(data);

  // One marker per stage (not clipped, so a point on the frame stays whole).
  const marks = el("g", { class: "points" });
  // Unloading markers first, so a loading point on the same spot (a reversible curve) shows
  // inside the open square.
  const order = curve.map((p, i) => [p, i]);
  order.sort((a, b) => (a[0].branch === "unloading" ? 0 : 1) - (b[0].branch === "unloading" ? 0 : 1));
  order.forEach(([p, i]) => {
    if (!(p.stress_kpa > 0 && Number.isFinite(p.void_ratio))) return;
    const cx = x(p.stress_kpa);
    const cy = y(p.void_ratio);
    const cls = `point ${p.branch === "unloading" ? "unloading" : "loading"}${p.converged === false ? " unconverged" : ""}`;
    const node =
      p.branch === "unloading"
        ? el("rect", { x: cx - 4.5, y: cy - 4.5, width: 9, height: 9, class: cls, "data-stage": i })
        : el("circle", { cx, cy, r: 4.5, class: cls, "data-stage": i });
    node.append(
      el(
        "title",
        {},
        `stage ${i + 1} (${p.branch}): σ′ = ${fmtStress(p.stress_kpa)} kPa, e = ${p.void_ratio.toFixed(4)}${p.converged === false ? ", not converged" : ""}`,
      ),
    );
    marks.append(node);
  });
  svg.append(marks);

  // Fit labels outside the loop the two branches enclose: Cc above-right of the middle of its
  // (falling) line, Cs below-left of its line; kept inside the plotting area. Too narrow a plot
  // has no room for them: the values are in the text above it.
  for (const f of narrow ? [] : fits) {
    const mx = (x(f.line.x0) + x(f.line.x1)) / 2;
    const my = (y(f.line.y0) + y(f.line.y1)) / 2;
    const cc = f.key === "cc";
    const label = `${f.label} = ${f.fit.value.toFixed(3)} (${fmtStress(f.fit.from_kpa)}–${fmtStress(f.fit.to_kpa)} kPa)`;
    const approx = label.length * 6.6;
    let tx = mx + (cc ? 12 : -12);
    let anchor = cc ? "start" : "end";
    if (cc && tx + approx > m.left + iw - 4) {
      tx = mx - 12;
      anchor = "end";
      if (tx - approx < m.left + 4) tx = m.left + 4 + approx;
    } else if (!cc && tx - approx < m.left + 4) {
      tx = mx + 12;
      anchor = "start";
    }
    const ty = Math.min(Math.max(my + (cc ? -8 : 20), m.top + 14), m.top + ih - 6);
    svg.append(el("text", { x: tx, y: ty, "text-anchor": anchor, class: `fit-label fit-label-${f.key}` }, label));
  }

  // Legend, in a row above the plotting area.
  const lg = el("g", { class: "legend", transform: `translate(${m.left} 16)` });
  const rows = [
    ["loading", (g) => g.append(el("circle", { cx: 8, cy: 0, r: 4.5, class: "point loading" }))],
    ["unloading", (g) => g.append(el("rect", { x: 3.5, y: -4.5, width: 9, height: 9, class: "point unloading" }))],
  ];
  for (const f of fits) rows.push([`${f.label} fit`, (g) => g.append(el("line", { x1: 0, x2: 16, y1: 0, y2: 0, class: `fit fit-${f.key}` }))]);
  rows.forEach(([name, draw], i) => {
    const [lx, ly] = legendPos[legendNames.indexOf(name)] || [0, 0];
    const g = el("g", { transform: `translate(${lx} ${ly})` });
    draw(g);
    g.append(el("text", { x: 22, y: 4, class: "legend-label" }, name));
    lg.append(g);
  });
  svg.append(lg);

  container.append(svg);
  return svg;
}
