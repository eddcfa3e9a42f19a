// The claydem page: job list with live progress, a job's view, the submit form, the predict panel.

import { api, ApiError, getToken, setToken } from "./api.js";
import { renderPlot } from "./plot.js";

const $ = (sel) => document.querySelector(sel);
const ACTIVE = new Set(["queued", "running"]);
const DONE = new Set(["succeeded", "done"]);
const PAGE_SIZE = 20; // jobs per page of the list
const MAX_STREAMS = 3; // EventSource connections kept open at once (browsers allow ~6 per host)

const state = {
  page: 1,
  pages: null,
  status: "",
  jobs: [], // the current page of the list
  current: null, // id of the job in the job view
  currentJob: null,
  streams: new Map(), // id -> EventSource
  live: new Map(), // id -> latest progress {fraction, stage, stages, ...}
  specs: new Map(), // id -> spec (the list's summaries carry no spec; a spec never changes)
  pollTimer: null,
};

// ---------------------------------------------------------------- helpers

function text(node, value) {
  node.textContent = value == null ? "" : String(value);
  return node;
}

function h(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k === "class") node.className = v;
    else if (k === "dataset") Object.assign(node.dataset, v);
    else node.setAttribute(k, v === true ? "" : String(v));
  }
  for (const c of children) if (c !== undefined && c !== null) node.append(c);
  return node;
}

function fmtNum(v, digits = 3) {
  return typeof v === "number" && Number.isFinite(v) ? String(Number(v.toPrecision(digits))) : "–";
}

function fmtSeconds(s) {
  if (typeof s !== "number" || !Number.isFinite(s)) return "–";
  if (s < 1) return `${(s * 1000).toFixed(0)} ms`;
  if (s < 60) return `${s.toFixed(1)} s`;
  // Round to the unit shown first, so 59.6 s past a minute reads "2 min 0 s", not "1 min 60 s".
  const secs = Math.round(s);
  if (secs < 3600) return `${Math.floor(secs / 60)} min ${secs % 60} s`;
  const mins = Math.round(s / 60);
  return `${Math.floor(mins / 60)} h ${mins % 60} min`;
}

function parseTime(t) {
  if (t == null) return null;
  if (typeof t === "number") return t > 1e12 ? t : t * 1000;
  const ms = Date.parse(t);
  return Number.isFinite(ms) ? ms : null;
}

/** The spec of a job, whether the server nests it under `spec` or not. */
function specOf(job) {
  return job.spec || state.specs.get(job.id) || {};
}

function jobName(job) {
  const s = specOf(job);
  return job.name || s.name || `job ${String(job.id).slice(0, 8)}`;
}

/** Progress 0..1 of a job from its latest event or its record. */
function progressOf(job) {
  if (DONE.has(job.status)) return 1;
  const live = state.live.get(job.id);
  if (live && typeof live.fraction === "number") return live.fraction;
  const p = job.progress;
  if (typeof p === "number") return p;
  if (p && typeof p.fraction === "number") return p.fraction;
  return 0;
}

/** "stage 3 of 13 · step 1200 · e = 2.341" for a running job, from its latest report. */
function stageText(job) {
  const live = state.live.get(job.id);
  const p = (live && typeof live.stage === "number" ? live : null) ||
    (job.current && typeof job.current === "object" ? job.current : null) || { stage: job.stage, stages: job.stages };
  if (typeof p.stage !== "number") return "";
  const parts = [p.stages ? `stage ${p.stage + 1} of ${p.stages}` : `stage ${p.stage + 1}`];
  if (typeof p.step === "number" && p.step > 0) parts.push(`step ${p.step.toLocaleString("en-US")}`);
  if (typeof p.void_ratio === "number") parts.push(`e = ${p.void_ratio.toFixed(3)}`);
  return parts.join(" · ");
}

function wallTimeOf(job) {
  const r = job.result;
  if (r && typeof r.wall_time_s === "number") return r.wall_time_s;
  if (typeof job.wall_time_s === "number") return job.wall_time_s;
  const start = parseTime(job.started_at);
  if (start == null) return null;
  const end = parseTime(job.finished_at) ?? (ACTIVE.has(job.status) ? Date.now() : null);
  return end == null ? null : Math.max(0, (end - start) / 1000);
}

/** For a running job, how long the rest may take: its pace so far over what is left of its
 * progress, which counts every stage at its whole step budget (an upper estimate where stages
 * converge early); null before there is a pace to go by. */
function timeLeft(job) {
  const wall = wallTimeOf(job);
  const f = progressOf(job);
  if (job.status !== "running" || wall == null || wall < 5 || !(f > 0.001 && f < 1)) return null;
  return `up to ~${fmtSeconds((wall * (1 - f)) / f)} left`;
}

/** Fill a wall-time cell: the time so far and, below it, the estimate of the time left. */
function paintWall(cell, job) {
  const left = timeLeft(job);
  cell.replaceChildren(fmtSeconds(wallTimeOf(job)), ...(left ? [h("span", { class: "eta" }, left)] : []));
  return cell;
}

function errorText(job) {
  const e = job.error;
  if (!e) return "";
  if (typeof e === "string") return e;
  return e.message || e.error || JSON.stringify(e);
}

// ---------------------------------------------------------------- token

function initToken() {
  const input = $("#token");
  input.value = getToken();
  $("#token-form").addEventListener("submit", (ev) => {
    ev.preventDefault();
    setToken(input.value.trim());
    text($("#token-note"), input.value.trim() ? "Token saved for this tab." : "No token set.");
  });
  $("#token-clear").addEventListener("click", () => {
    input.value = "";
    setToken("");
    text($("#token-note"), "Token forgotten.");
  });
}

function authProblem(err) {
  if (err instanceof ApiError && (err.status === 401 || err.status === 403)) {
    const msg = getToken()
      ? "The server refused the API token. Check it in the token field at the top."
      : "This server needs an API token: enter it in the token field at the top.";
    text($("#token-note"), msg);
    return msg;
  }
  return null;
}

// ---------------------------------------------------------------- job list

function statusBadge(status) {
  return h("span", { class: `status status-${status}` }, status || "?");
}

function progressCell(job) {
  const frac = progressOf(job);
  const pct = Math.round(frac * 100);
  const bar = h("progress", {
    max: "1",
    value: String(frac),
    "aria-label": `Progress of ${jobName(job)}`,
    dataset: { job: job.id },
  });
  return h("td", { class: "progress-cell" }, bar, h("span", { class: "pct", dataset: { pct: job.id } }, `${pct} %`));
}

function renderJobs() {
  const rows = $("#job-rows");
  const frag = document.createDocumentFragment();
  for (const job of state.jobs) {
    const s = specOf(job);
    const frac = s.mixture?.montmorillonite_fraction ?? job.montmorillonite_fraction;
    const conc = s.fluid?.concentration_mol_per_l ?? job.concentration_mol_per_l;
    const model = s.model || job.model || "–";
    const tr = h(
      "tr",
      { dataset: { id: job.id, status: job.status }, class: job.id === state.current ? "selected" : "" },
      h("td", { class: "name" }, h("a", { href: `#/jobs/${encodeURIComponent(job.id)}`, class: "job-link" }, jobName(job))),
      h("td", { class: "num", "data-label": "fraction" }, fmtNum(frac)),
      h("td", { class: "num conc", "data-label": "mol/L" }, fmtNum(conc)),
      h("td", { class: "model", "data-label": "model" }, model),
      h("td", { class: "st" }, statusBadge(job.status)),
      progressCell(job),
      paintWall(h("td", { class: "num wall", "data-label": "wall time" }), job),
    );
    frag.append(tr);
  }
  rows.replaceChildren(frag);
  $("#jobs-empty").hidden = state.jobs.length > 0;
  $("#page-prev").disabled = state.page <= 1;
  $("#page-next").disabled = state.pages != null ? state.page >= state.pages : state.jobs.length === 0;
  text($("#page-label"), state.pages ? `page ${state.page} of ${state.pages}` : `page ${state.page}`);
}

// `GET /api/jobs` answers {jobs, total, limit, offset, next_offset}.
async function refreshJobs() {
  try {
    const data = await api.listJobs(state.status, PAGE_SIZE, (state.page - 1) * PAGE_SIZE);
    const jobs = Array.isArray(data) ? data : data.jobs || [];
    state.jobs = jobs;
    state.pages = typeof data.total === "number" ? Math.max(1, Math.ceil(data.total / PAGE_SIZE)) : null;
    if (state.pages && state.page > state.pages) {
      state.page = state.pages;
      refreshJobs();
      return;
    }
    text($("#jobs-error"), "");
    renderJobs();
    syncStreams();
    fetchSpecs();
  } catch (err) {
    text($("#jobs-error"), `Could not load the job list: ${err.message}`);
  }
  schedulePoll();
}

/** Fetch the specs the list has not seen yet (for the concentration column), one at a time. */
let fetchingSpecs = false;
async function fetchSpecs() {
  if (fetchingSpecs) return;
  fetchingSpecs = true;
  try {
    for (const job of [...state.jobs]) {
      if (job.spec || state.specs.has(job.id)) continue;
      try {
        const full = await api.getJob(job.id);
        state.specs.set(job.id, full.spec || {});
      } catch {
        state.specs.set(job.id, {});
      }
      const cell = document.querySelector(`tr[data-id="${CSS.escape(job.id)}"] .conc`);
      if (cell) text(cell, fmtNum(specOf(job).fluid?.concentration_mol_per_l));
    }
  } finally {
    fetchingSpecs = false;
  }
}

function schedulePoll() {
  clearTimeout(state.pollTimer);
  const busy = state.jobs.some((j) => ACTIVE.has(j.status));
  state.pollTimer = setTimeout(refreshJobs, busy ? 2000 : 8000);
}

/** Update one job's progress bar (list and view) without redrawing anything else. */
function paintProgress(id) {
  const job = state.jobs.find((j) => j.id === id) || (state.currentJob?.id === id ? state.currentJob : null);
  if (!job) return;
  const frac = progressOf(job);
  for (const bar of document.querySelectorAll(`progress[data-job="${CSS.escape(id)}"]`)) bar.value = frac;
  for (const pct of document.querySelectorAll(`[data-pct="${CSS.escape(id)}"]`)) text(pct, `${Math.round(frac * 100)} %`);
  if (state.current === id) paintViewProgress(job);
}

// ---------------------------------------------------------------- live events (SSE)

function parseData(ev) {
  try {
    return ev.data ? JSON.parse(ev.data) : {};
  } catch {
    return { message: ev.data };
  }
}

function findJob(id) {
  return state.jobs.find((j) => j.id === id) || (state.currentJob?.id === id ? state.currentJob : null);
}

// A `progress` event: {job, status, fraction, current: {stage, stages, step, ...} | null}.
function onProgress(id, data) {
  const detail = data.current && typeof data.current === "object" ? data.current : {};
  const fraction = typeof data.fraction === "number" ? data.fraction : detail.fraction;
  state.live.set(id, { ...detail, fraction: fraction ?? state.live.get(id)?.fraction ?? 0 });
  const job = findJob(id);
  const status = typeof data.status === "string" ? data.status : null;
  if (job && status && ACTIVE.has(status) && job.status !== status) {
    job.status = status;
    if (status === "running" && !job.started_at) job.started_at = new Date().toISOString();
    const row = document.querySelector(`tr[data-id="${CSS.escape(id)}"]`);
    if (row) {
      row.dataset.status = status;
      const badge = row.querySelector(".status");
      badge.className = `status status-${status}`;
      text(badge, status);
    }
  }
  paintProgress(id);
}

function onFinal(id) {
  closeStream(id);
  refreshJobs();
  if (state.current === id) loadJob(id, { keepFocus: true });
}

function openStream(id) {
  if (state.streams.has(id)) return;
  const es = new EventSource(api.eventsUrl(id));
  state.streams.set(id, es);
  const progress = (ev) => onProgress(id, parseData(ev));
  // The final event: `result` (the result JSON) or `error` ({status, error}); then the stream ends.
  const final = (ev) => {
    const d = parseData(ev);
    if (d && Array.isArray(d.curve)) state.live.set(id, { fraction: 1 });
    onFinal(id);
  };
  es.addEventListener("progress", progress);
  es.addEventListener("result", final);
  // A named `error` event carries data; the connection's own error event does not.
  es.addEventListener("error", (ev) => {
    if (ev.data !== undefined) {
      final(ev);
    } else if (es.readyState === EventSource.CLOSED) {
      closeStream(id);
      refreshJobs();
    }
  });
}

function closeStream(id) {
  const es = state.streams.get(id);
  if (es) {
    es.close();
    state.streams.delete(id);
  }
}

/** Keep an event stream open for the shown job and the first active jobs of the list. */
function syncStreams() {
  const want = [];
  if (state.currentJob && ACTIVE.has(state.currentJob.status)) want.push(state.currentJob.id);
  const active = state.jobs.filter((j) => ACTIVE.has(j.status));
  active.sort((a, b) => (a.status === b.status ? 0 : a.status === "running" ? -1 : 1));
  for (const j of active) if (want.length < MAX_STREAMS && !want.includes(j.id)) want.push(j.id);
  for (const id of [...state.streams.keys()]) if (!want.includes(id)) closeStream(id);
  for (const id of want) openStream(id);
}

// ---------------------------------------------------------------- job view

function paintViewProgress(job) {
  const frac = progressOf(job);
  const bar = $("#jv-progress");
  bar.value = frac;
  bar.dataset.job = job.id;
  const pct = $("#jv-progress-text");
  pct.dataset.pct = job.id;
  text(pct, `${Math.round(frac * 100)} %`);
  const st = $("#jv-status");
  st.className = `status status-${job.status}`;
  text(st, job.status);
  text($("#jv-stage"), ACTIVE.has(job.status) ? stageText(job) : "");
  $("#cancel-btn").hidden = !ACTIVE.has(job.status);
  $("#delete-btn").hidden = ACTIVE.has(job.status);
}

function renderIndex(node, label, fit, what) {
  if (!fit) {
    text(node, `${label}: not available (${what})`);
    return;
  }
  node.replaceChildren(
    h("strong", {}, `${label} = ${fit.value.toFixed(3)}`),
    ` over ${fmtNum(fit.from_kpa, 4)}–${fmtNum(fit.to_kpa, 4)} kPa, ${fit.points} points, R² = ${fit.r2.toFixed(4)}`,
    fit.unconverged_points > 0
      ? `; ${fit.unconverged_points} of them did not converge (an estimate)`
      : "",
  );
}

function renderStages(curve) {
  const frag = document.createDocumentFragment();
  curve.forEach((p, i) => {
    frag.append(
      h(
        "tr",
        { class: p.converged === false ? "unconverged" : "" },
        h("td", { class: "num" }, String(i + 1)),
        h("td", {}, p.branch),
        h("td", { class: "num" }, fmtNum(p.stress_kpa, 5)),
        h("td", { class: "num" }, fmtNum(p.measured_stress_kpa, 4)),
        h("td", { class: "num" }, typeof p.void_ratio === "number" ? p.void_ratio.toFixed(4) : "–"),
        h("td", { class: "num" }, p.steps == null ? "–" : Number(p.steps).toLocaleString("en-US")),
        p.converged === false
          ? h("td", { class: "reason" }, h("strong", {}, "no"), p.reason ? h("span", { class: "note" }, ` — ${p.reason}`) : null)
          : h("td", {}, "yes"),
      ),
    );
  });
  $("#stage-rows").replaceChildren(frag);
}

let plotObserver = null;

/** The job view's wall time, with the estimate of the time left while it runs. */
function paintViewWall(job) {
  const wall = wallTimeOf(job);
  const left = timeLeft(job);
  text($("#jv-wall"), wall == null ? "" : `wall time ${fmtSeconds(wall)}${left ? ` · ${left}` : ""}`);
}

function renderJobView(job) {
  state.currentJob = job;
  if (job.spec) state.specs.set(job.id, job.spec);
  $("#job-view").hidden = false;
  text($("#job-h"), jobName(job));
  paintViewProgress(job);
  paintViewWall(job);

  const err = errorText(job);
  const errBox = $("#jv-error");
  errBox.hidden = !(err && !DONE.has(job.status));
  if (job.status === "cancelled") {
    errBox.hidden = false;
    text(errBox, err && err !== "cancelled" ? `Cancelled: ${err}` : "This job was cancelled.");
  } else {
    text(errBox, err ? `Failed: ${err}` : "");
  }

  const result = job.result;
  const warnings = (result && result.warnings) || [];
  const wl = $("#jv-warnings");
  wl.replaceChildren(...warnings.map((w) => h("li", {}, w)));
  wl.hidden = warnings.length === 0;

  const box = $("#jv-result");
  if (result && Array.isArray(result.curve)) {
    box.hidden = false;
    renderIndex($("#jv-cc"), "Cc", result.cc, "fewer than two loading stages");
    renderIndex($("#jv-cs"), "Cs", result.cs, "no unloading stages");
    renderStages(result.curve);
    $("#dl-json").href = api.resultUrl(job.id);
    $("#dl-json").setAttribute("download", `claydem-${job.id}.json`);
    $("#dl-csv").href = api.csvUrl(job.id);
    $("#dl-csv").setAttribute("download", `claydem-${job.id}.csv`);
    const plot = $("#plot");
    renderPlot(plot, result);
    if (plotObserver) plotObserver.disconnect();
    let lastWidth = plot.clientWidth;
    plotObserver = new ResizeObserver(() => {
      if (Math.abs(plot.clientWidth - lastWidth) > 4 && state.currentJob === job) {
        lastWidth = plot.clientWidth;
        renderPlot(plot, result);
      }
    });
    plotObserver.observe(plot);
  } else {
    box.hidden = true;
  }
  text($("#jv-spec"), JSON.stringify(specOf(job), null, 2));
  for (const tr of document.querySelectorAll("#job-rows tr")) tr.classList.toggle("selected", tr.dataset.id === job.id);
  syncStreams();
}

async function loadJob(id, { keepFocus = false } = {}) {
  state.current = id;
  try {
    let job = await api.getJob(id);
    if (job.job) job = job.job;
    if (state.current !== id) return;
    if (DONE.has(job.status) && !job.result) {
      try {
        job.result = await api.getResult(id);
      } catch {
        // Shown without the curve; the list still updates.
      }
    }
    renderJobView(job);
    if (!keepFocus) $("#job-h").focus();
  } catch (err) {
    $("#job-view").hidden = false;
    text($("#job-h"), "Job");
    const errBox = $("#jv-error");
    errBox.hidden = false;
    text(errBox, err instanceof ApiError && err.status === 404 ? "No such job (it may have been deleted)." : `Could not load the job: ${err.message}`);
    $("#jv-result").hidden = true;
    $("#cancel-btn").hidden = true;
    $("#delete-btn").hidden = true;
  }
}

function closeJobView() {
  state.current = null;
  state.currentJob = null;
  $("#job-view").hidden = true;
  for (const tr of document.querySelectorAll("#job-rows tr.selected")) tr.classList.remove("selected");
  syncStreams();
}

function initJobView() {
  $("#job-h").setAttribute("tabindex", "-1");
  $("#close-btn").addEventListener("click", () => {
    location.hash = "#/";
  });
  $("#cancel-btn").addEventListener("click", async () => {
    const id = state.current;
    if (!id) return;
    const btn = $("#cancel-btn");
    btn.disabled = true;
    try {
      await api.cancel(id);
      await loadJob(id, { keepFocus: true });
      refreshJobs();
    } catch (err) {
      const box = $("#jv-error");
      box.hidden = false;
      text(box, authProblem(err) || `Could not cancel: ${err.message}`);
    } finally {
      btn.disabled = false;
    }
  });
  $("#delete-btn").addEventListener("click", async () => {
    const id = state.current;
    if (!id || !confirm("Delete this job and its result?")) return;
    try {
      await api.remove(id);
      location.hash = "#/";
      refreshJobs();
    } catch (err) {
      const box = $("#jv-error");
      box.hidden = false;
      text(box, authProblem(err) || `Could not delete: ${err.message}`);
    }
  });
}

// ---------------------------------------------------------------- routing

function route() {
  const m = location.hash.match(/^#\/jobs\/(.+)$/);
  if (m) loadJob(decodeURIComponent(m[1]));
  else closeJobView();
}

// ---------------------------------------------------------------- submit form

function clearErrors() {
  for (const p of document.querySelectorAll("#job-form .field-error")) text(p, "");
  for (const c of document.querySelectorAll("#job-form [aria-invalid]")) c.removeAttribute("aria-invalid");
}

/** Show `message` beside the field whose error slot names `pointer` (or the longest prefix). */
function showFieldError(pointer, message) {
  const slots = [...document.querySelectorAll("#job-form .field-error[data-pointer]")];
  // The slot of that field; else of the field holding it (`/loading/stages_kpa/3`); else the
  // first field under it (`/loading`).
  let slot = slots.find((s) => s.dataset.pointer === pointer);
  if (!slot && pointer) {
    slot = slots
      .filter((s) => pointer.startsWith(`${s.dataset.pointer}/`))
      .sort((a, b) => b.dataset.pointer.length - a.dataset.pointer.length)[0];
  }
  if (!slot && pointer) slot = slots.find((s) => s.dataset.pointer.startsWith(`${pointer}/`));
  const details = slot && slot.closest("details");
  if (details) details.open = true;
  if (!slot) {
    text($("#err-form"), pointer ? `${pointer}: ${message}` : message);
    return null;
  }
  text(slot, message);
  const control = slot.closest(".field")?.querySelector("input, select") || null;
  const owner = document.querySelector(`[aria-describedby~="${slot.id}"]`);
  const target = owner && owner.matches("input, select") ? owner : control;
  if (target) target.setAttribute("aria-invalid", "true");
  return target;
}

function numberField(id, pointer, errors) {
  const input = $(id);
  const raw = input.value.trim();
  if (raw === "") return undefined;
  const v = Number(raw);
  if (!Number.isFinite(v)) {
    errors.push([pointer, "enter a number"]);
    return undefined;
  }
  return v;
}

/** A comma- or space-separated list of numbers; undefined when empty. */
function listField(id, pointer, errors) {
  const raw = $(id).value.trim();
  if (raw === "") return undefined;
  if (/^none$/i.test(raw)) return [];
  const parts = raw.split(/[\s,;]+/).filter(Boolean);
  const values = parts.map(Number);
  const bad = parts.findIndex((p, i) => !Number.isFinite(values[i]));
  if (bad >= 0) {
    errors.push([pointer, `"${parts[bad]}" is not a number`]);
    return undefined;
  }
  return values;
}

function buildSpec() {
  const errors = [];
  const name = $("#f-name").value.trim();
  const fraction = numberField("#f-fraction", "/mixture/montmorillonite_fraction", errors);
  const conc = numberField("#f-concentration", "/fluid/concentration_mol_per_l", errors);
  const particles = numberField("#f-particles", "/sample/particles", errors);
  const model = document.querySelector('input[name="model"]:checked')?.value || "theory";
  const spec = {
    model,
    mixture: {},
    fluid: {
      valence: Number($("#f-valence").value),
      boundary_condition: $("#f-bc").value,
    },
    minerals: { montmorillonite: { flexible: $("#f-flexible").checked } },
    van_der_waals: $("#f-vdw").checked,
    sample: {},
  };
  if (name) spec.name = name;
  if (fraction !== undefined) spec.mixture.montmorillonite_fraction = fraction;
  if (conc !== undefined) spec.fluid.concentration_mol_per_l = conc;
  if (particles !== undefined) spec.sample.particles = particles;
  const stages = listField("#f-stages", "/loading/stages_kpa", errors);
  const unloading = listField("#f-unloading", "/loading/unloading_kpa", errors);
  if (stages !== undefined || unloading !== undefined) {
    spec.loading = {};
    if (stages !== undefined) spec.loading.stages_kpa = stages;
    if (unloading !== undefined) spec.loading.unloading_kpa = unloading;
  }
  spec.sample.fabric = $("#f-fabric").value;
  const seed = numberField("#f-seed", "/sample/seed", errors);
  if (seed !== undefined) spec.sample.seed = seed;
  const maxSteps = numberField("#f-max-steps", "/solver/max_steps_per_stage", errors);
  if (maxSteps !== undefined) spec.solver = { max_steps_per_stage: maxSteps };
  return { spec, errors };
}

function initForm() {
  const form = $("#job-form");
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    clearErrors();
    const status = $("#submit-status");
    const { spec, errors } = buildSpec();
    if (errors.length) {
      let first = null;
      for (const [ptr, msg] of errors) first = showFieldError(ptr, msg) || first;
      text(status, "Fix the marked field.");
      if (first) first.focus();
      return;
    }
    const btn = $("#submit-btn");
    btn.disabled = true;
    text(status, "Submitting…");
    try {
      const { status: code, data } = await api.submit(spec);
      const job = data.job || data;
      text(status, code === 200 ? "Same spec as an earlier job: showing its result." : "Job submitted.");
      state.page = 1;
      refreshJobs();
      if (job && job.id) location.hash = `#/jobs/${encodeURIComponent(job.id)}`;
    } catch (err) {
      const auth = authProblem(err);
      if (auth) {
        text($("#err-form"), auth);
        text(status, "");
        $("#token").focus();
      } else if (err instanceof ApiError && err.status < 500 && err.body && (err.field !== undefined || err.body.error)) {
        const target = showFieldError(err.field || "", err.message);
        text(status, "The server refused the spec.");
        if (target) target.focus();
      } else {
        text($("#err-form"), `Could not submit: ${err.message}`);
        text(status, "");
      }
    } finally {
      btn.disabled = false;
    }
  });
  // Editing a field clears its error.
  form.addEventListener("input", (ev) => {
    const t = ev.target;
    if (t.getAttribute("aria-invalid")) {
      t.removeAttribute("aria-invalid");
      const ids = (t.getAttribute("aria-describedby") || "").split(/\s+/);
      for (const id of ids) if (id) text(document.getElementById(id), "");
    }
  });
}

// ---------------------------------------------------------------- predict panel

/** The predict route's query: the fraction of the slider, the rest of the form's spec. */
function predictParams(fraction) {
  const { spec } = buildSpec();
  const q = {
    montmorillonite_fraction: fraction,
    concentration_mol_per_l: spec.fluid.concentration_mol_per_l,
    valence: spec.fluid.valence,
    boundary_condition: spec.fluid.boundary_condition,
    van_der_waals: spec.van_der_waals,
    "minerals.montmorillonite.flexible": spec.minerals.montmorillonite.flexible,
    particles: spec.sample.particles,
    fabric: spec.sample.fabric,
  };
  if (spec.solver && spec.solver.max_steps_per_stage !== undefined) {
    q["solver.max_steps_per_stage"] = spec.solver.max_steps_per_stage;
  }
  return q;
}

// {montmorillonite_fraction, cc, cs, source: dem | interpolated | theory, runs, spread: {cc, cs},
//  estimates: {cc, cs}: how many of those runs fit stages that did not converge,
//  notes: what to know before trusting it, in words}
function showPrediction(d, fraction) {
  const out = document.querySelector(".predict-out");
  out.dataset.fraction = String(fraction);
  out.removeAttribute("aria-busy");
  const val = (v) => (typeof v === "number" ? v : v && typeof v.value === "number" ? v.value : null);
  const fmt = (v, sd) => {
    const x = val(v);
    if (x == null) return "–";
    return typeof sd === "number" && sd > 0 ? `${x.toFixed(3)} ± ${sd.toFixed(3)}` : x.toFixed(3);
  };
  text($("#p-cc"), fmt(d.cc, d.spread?.cc));
  text($("#p-cs"), fmt(d.cs, d.spread?.cs));
  const src = typeof d.source === "string" ? d.source : d.source ? JSON.stringify(d.source) : "–";
  const runs = typeof d.runs === "number" && d.runs > 0 ? ` (${d.runs} DEM run${d.runs === 1 ? "" : "s"})` : "";
  const est = Math.max(Number(d.estimates?.cc) || 0, Number(d.estimates?.cs) || 0);
  const estimate = est > 0 ? `; ${est} of them an estimate (its fit spans stages that did not converge)` : "";
  text($("#p-source"), `${src}${runs}${estimate}`);
  const notes = $("#p-notes");
  notes.replaceChildren(
    ...(Array.isArray(d.notes) ? d.notes : []).filter((n) => typeof n === "string").map((n) => {
      const li = document.createElement("li");
      li.textContent = n;
      return li;
    }),
  );
  text($("#p-error"), "");
}

async function initPredict() {
  const panel = $("#predict");
  const slider = $("#p-fraction");
  const out = $("#p-fraction-out");
  let seq = 0;
  const ask = async () => {
    const mine = ++seq;
    const f = Number(slider.value);
    text(out, f.toFixed(2));
    try {
      const d = await api.predict(predictParams(f));
      if (mine === seq) showPrediction(d, f);
    } catch (err) {
      if (mine === seq) {
        document.querySelector(".predict-out").removeAttribute("aria-busy");
        text($("#p-error"), err.message);
      }
    }
  };
  try {
    const d = await api.predict(predictParams(Number(slider.value)));
    panel.hidden = false;
    showPrediction(d, Number(slider.value));
  } catch (err) {
    // Only a route that answers shows the panel: 404 / 405 mean the server has none yet.
    if (err instanceof ApiError && err.status !== 404 && err.status !== 405 && err.status < 500) {
      panel.hidden = false;
      text($("#p-error"), err.message);
    } else {
      return;
    }
  }
  // Refine: the server queues the DEM runs the prediction lacks (needs the token, if any).
  $("#p-refine").addEventListener("click", async () => {
    const btn = $("#p-refine");
    btn.disabled = true;
    text($("#p-refine-status"), "Queueing…");
    try {
      const d = await api.predict({ ...predictParams(Number(slider.value)), refine: true });
      const n = Array.isArray(d.jobs) ? d.jobs.length : 0;
      text($("#p-refine-status"), n ? `Queued ${n} DEM run${n === 1 ? "" : "s"}; see the job list.` : "Nothing to queue: the runs exist.");
      showPrediction(d, Number(slider.value));
      refreshJobs();
    } catch (err) {
      text($("#p-refine-status"), "");
      text($("#p-error"), authProblem(err) || err.message);
    } finally {
      btn.disabled = false;
    }
  });
  let timer = null;
  slider.addEventListener("input", () => {
    text(out, Number(slider.value).toFixed(2));
    document.querySelector(".predict-out").setAttribute("aria-busy", "true");
    clearTimeout(timer);
    timer = setTimeout(ask, 120);
  });
  for (const id of ["#f-concentration", "#f-valence", "#f-bc", "#f-vdw"]) {
    $(id).addEventListener("change", () => {
      clearTimeout(timer);
      timer = setTimeout(ask, 120);
    });
  }
}

// ---------------------------------------------------------------- start

function init() {
  initToken();
  initForm();
  initJobView();
  $("#status-filter").addEventListener("change", (ev) => {
    state.status = ev.target.value;
    state.page = 1;
    refreshJobs();
  });
  $("#page-prev").addEventListener("click", () => {
    if (state.page > 1) {
      state.page -= 1;
      refreshJobs();
    }
  });
  $("#page-next").addEventListener("click", () => {
    state.page += 1;
    refreshJobs();
  });
  window.addEventListener("hashchange", route);
  document.addEventListener("visibilitychange", () => {
    if (!document.hidden) refreshJobs();
  });
  // Wall times of running jobs tick every second.
  setInterval(() => {
    for (const job of state.jobs) {
      if (job.status !== "running") continue;
      const cell = document.querySelector(`tr[data-id="${CSS.escape(job.id)}"] .wall`);
      if (cell) paintWall(cell, job);
    }
    const shown = state.currentJob;
    if (shown && shown.status === "running" && !$("#job-view").hidden) paintViewWall(shown);
  }, 1000);
  refreshJobs();
  route();
  initPredict();
  document.documentElement.dataset.ready = "true";
}

init();
