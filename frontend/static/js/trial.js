// Trial page: facts, the σ / wrench / mode plot (paper Fig. 9 style), the annotation panel with
// keyboard shortcuts and its history, and the embedded 3D replay.
import { api, ApiError, el, readQuery, roleAtLeast, setJsonTwin, showFieldError, showPageError, startPage, when }
  from "./api.js";
import { renderLineage } from "./lineage.js";

const root = document.getElementById("trial-root");
const trialId = Number(root.dataset.trialId);
const form = document.getElementById("annotation-form");
const WRENCH = ["fx", "fy", "fz", "tx", "ty", "tz"];
const OBJECT = ["load", "load_limit", "event"]; // sim trials: the load the overload rule checks, and the give
const LANE_KEYS = { q: "right", w: "middle_right", e: "middle_left", r: "left", x: "" };
const SIM_JUDGED = ["sim", "rehearsal"]; // the simulator decided the outcome (the API asks to confirm an override)
const QUEUE_FILTERS = ["task", "method", "experiment_id"];
let trial;

// τ as the trial ran it, as the API settles it (trial.tau: what the trial recorded, else its config's); none for
// a trial that never compared σ with a τ (a method without one, a mode held fixed), and then no τ line.
function threshold(t) {
  if (typeof t.tau !== "number") return null;
  const recorded = t.info && typeof t.info.tau === "number";
  return { tau: t.tau, from: recorded ? "recorded by the trial" : "the trial's config" };
}

// Intervals where the mode trace says h (1): [[t_start, t_end], ...]
export function highModeSpans(t, mode) {
  const spans = [];
  let start = null;
  for (let i = 0; i < t.length; i += 1) {
    const high = mode[i] >= 0.5;
    if (high && start === null) start = t[i];
    if (!high && start !== null) { spans.push([start, t[i]]); start = null; }
  }
  if (start !== null) spans.push([start, t[t.length - 1]]);
  return spans;
}

function facts(t) {
  const rows = [["task", t.task], ["method", t.method], ["source", t.source], ["seed", t.seed ?? "–"],
    ["outcome", t.eff_outcome], ["failure category", t.eff_failure_category || "–"], ["lane", t.eff_lane || "none"],
    ["duration", `${t.duration_s.toFixed(2)} s`], ["abort reason", t.abort_reason || "–"],
    ["annotations", t.annotation_count],
    ["job", t.job_id ? el("a", { href: `/jobs/${t.job_id}` }, t.job_id) : "–"], ["created", when(t.created_at)]];
  if (t.eff_outcome !== t.outcome) rows.push(["run reported", t.outcome]);
  document.getElementById("trial-facts").replaceChildren(...rows.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
  document.getElementById("trial-title").textContent = `${t.method} · ${t.task} · ${t.source}`;
  const origin = document.getElementById("trial-origin");
  if (t.source === "rehearsal") {
    origin.textContent = "Rehearsal: this trial ran on the simulated robot (fardp deploy --robot sim), and the simulator "
      + "judged its outcome. Rehearsals never pool with real trials.";
  } else if (t.source === "real" && t.info && t.info.robot === "sim") {
    origin.textContent = "This \"real\" trial came from --robot sim (uploaded before rehearsals had a source of their "
      + "own): it pools with real trials in the results.";
  }
  origin.hidden = !origin.textContent;
}

async function plotTraces(t) {
  const have = new Set(t.channels.map((c) => c.channel));
  const wanted = ["sigma", "mode", ...WRENCH, "contact_force", ...OBJECT].filter((c) => have.has(c));
  const div = document.getElementById("trace-plot");
  if (!wanted.length) {
    div.replaceChildren(el("p", { class: "hint" }, "This trial has no σ, mode or wrench channels."));
    return;
  }
  const series = await api(`/trials/${trialId}/traces`, { params: { channels: wanted.join(","), points: 1500 } });
  const tauLine = threshold(t);
  const data = [];
  if (series.sigma) {
    data.push({ name: "sigma", x: series.sigma.t, y: series.sigma.values, xaxis: "x", yaxis: "y", line: { color: "#1f4e9c" } });
    const t0 = series.sigma.t[0];
    const t1 = series.sigma.t[series.sigma.t.length - 1];
    if (tauLine) {
      const { tau, from } = tauLine;
      data.push({ name: "tau", x: [t0, t1], y: [tau, tau], xaxis: "x", yaxis: "y", mode: "lines",
        line: { dash: "dash", color: "#b03030" }, hovertemplate: `τ = ${tau} (${from})<extra></extra>` });
    }
  }
  for (const ch of [...WRENCH, "contact_force"]) {
    if (!series[ch]) continue;
    data.push({ name: ch, x: series[ch].t, y: series[ch].values, xaxis: "x", yaxis: "y2",
      visible: ch.startsWith("t") || ch === "contact_force" ? "legendonly" : true });
  }
  // the load against its rating: where "load" crosses "load limit" the trial failed with excess force
  if (series.load) {
    data.push({ name: "load", x: series.load.t, y: series.load.values, xaxis: "x", yaxis: "y2", line: { color: "#303030" } });
  }
  if (series.load_limit) {
    data.push({ name: "load limit", x: series.load_limit.t, y: series.load_limit.values, xaxis: "x", yaxis: "y2",
      line: { dash: "dot", color: "#b03030" } });
  }
  const shapes = [];
  const annotations = [];
  const give = series.event ? series.event.values.findIndex((v) => v >= 0.5) : -1;
  if (give >= 0) { // the click / toggle / tip: how the policy acts after it decides an overload
    const tg = series.event.t[give];
    shapes.push({ type: "line", xref: "x", yref: "paper", x0: tg, x1: tg, y0: 0, y1: 1,
      line: { dash: "dot", width: 1.5, color: "#2a7a2a" } });
    annotations.push({ x: tg, xref: "x", y: 1, yref: "paper", text: "object gave way", showarrow: false,
      xanchor: "left", font: { color: "#2a7a2a", size: 11 } });
  }
  if (series.mode) {
    data.push({ name: "mode", x: series.mode.t, y: series.mode.values, xaxis: "x", yaxis: "y3",
      line: { shape: "hv", color: "#d08020" } });
    for (const [a, b] of highModeSpans(series.mode.t, series.mode.values)) {
      shapes.push({ type: "rect", xref: "x", yref: "paper", x0: a, x1: b, y0: 0, y1: 1,
        fillcolor: "rgba(230, 140, 30, 0.15)", line: { width: 0 }, layer: "below" });
    }
  }
  await Plotly.newPlot(div, data, {
    height: 560, margin: { t: 20, r: 20, b: 40, l: 60 }, shapes, annotations, legend: { orientation: "h" },
    grid: { rows: 3, columns: 1, pattern: "coupled", roworder: "top to bottom" },
    xaxis: { title: { text: "t (s)" } },
    yaxis: { title: { text: "σ" }, domain: [0.58, 1] },
    yaxis2: { title: { text: "wrench (N, N·m)" }, domain: [0.2, 0.54] },
    yaxis3: { title: { text: "mode" }, domain: [0, 0.14], tickvals: [0, 1], ticktext: ["l", "h"], range: [-0.2, 1.2] },
  }, { displaylogo: false, responsive: true });
}

function radios(box, name, values, keyOf) {
  box.replaceChildren(...values.map((v, i) => el("label", {},
    el("input", { type: "radio", name, value: v }), ` ${v.replaceAll("_", " ") || "none"} `, el("kbd", {}, keyOf(v, i)))));
}

function setRadio(name, value) {
  const input = form.querySelector(`input[name="${name}"][value="${value ?? ""}"]`);
  if (input) input.checked = true;
  syncFailureEnabled();
}

function syncFailureEnabled() {
  // A successful trial has no failure category (the API refuses one).
  const success = form.outcome.value === "success";
  for (const input of form.querySelectorAll('input[name="failure_category"]')) input.disabled = success;
}

async function renderHistory() {
  const items = await api(`/trials/${trialId}/annotations`);
  document.getElementById("annotation-history").replaceChildren(...(items.length ? items.map((a, i) =>
    el("li", { class: i === 0 ? "current" : "" },
      el("strong", {}, a.outcome), a.failure_category ? ` · ${a.failure_category}` : "", ` · lane ${a.lane || "none"}`,
      a.note ? el("q", {}, a.note) : "", el("span", { class: "who" }, ` — ${a.user_name || "?"}, ${when(a.created_at)}`)))
    : [el("li", { class: "hint" }, "No annotations yet: the run's own outcome counts.")]));
}

// An annotated trial shows its newest annotation; an unannotated one starts empty (never the previous trial's
// choices, nor the run's provisional verdict), so that Enter cannot save a value nobody chose.
function prefill(t) {
  form.reset();
  const reported = [t.outcome, t.failure_category, t.lane && `lane ${t.lane}`].filter(Boolean).join(" · ");
  const judge = SIM_JUDGED.includes(t.source) ? "the simulator judged" : "the run reported";
  document.getElementById("run-reported").textContent = `${judge}: ${reported}`;
  if (t.annotation_count > 0) {
    setRadio("outcome", t.eff_outcome);
    setRadio("failure_category", t.eff_failure_category);
    setRadio("lane", t.eff_lane);
  }
  syncFailureEnabled();
}

// The annotation queue (real trials nobody annotated, oldest first) with the filters the queue page passed on.
function queueFilters() {
  const q = readQuery();
  return Object.fromEntries(QUEUE_FILTERS.filter((k) => q[k]).map((k) => [k, q[k]]));
}

async function nextInQueue() {
  const page = await api("/annotations/queue", { params: { ...queueFilters(), limit: 100 } });
  const rest = page.items.filter((t) => t.id !== trialId);
  return rest.find((t) => t.id > trialId) || rest[0];
}

async function nextUnannotated() {
  if (trial.source === "real") return nextInQueue();
  const page = await api("/trials", { params: { annotated: "false", source: trial.source, sort: "id", limit: 2 } });
  return page.items.find((t) => t.id !== trialId);
}

async function showQueuePosition() {
  if (trial.source !== "real" || readQuery().queue !== "1") return;
  const page = await api("/annotations/queue", { params: { ...queueFilters(), limit: 1 } });
  const box = document.getElementById("queue-position");
  box.replaceChildren(`${page.total} unannotated in `,
    el("a", { href: `/annotate?${new URLSearchParams(queueFilters())}` }, "the queue"));
  box.hidden = false;
}

function askToConfirm(body) {
  const box = document.getElementById("override-confirm");
  document.getElementById("override-text").textContent = `The simulator judged this trial ${trial.outcome}. `
    + `Record ${body.outcome} instead?`;
  box.hidden = false;
  document.getElementById("confirm-override").onclick = () => { box.hidden = true; save(true); };
  document.getElementById("keep-judged").onclick = () => { box.hidden = true; prefill(trial); };
  document.getElementById("confirm-override").focus();
}

async function save(confirmOverride = false) {
  const status = document.getElementById("save-status");
  if (!form.outcome.value) {
    showFieldError(form, new ApiError(0, "choose an outcome first (s, f or a)", "outcome"));
    return;
  }
  const body = {
    outcome: form.outcome.value,
    failure_category: form.outcome.value === "success" ? null : (form.failure_category.value || null),
    lane: form.lane.value || null,
    note: form.note.value,
    confirm_override: confirmOverride,
  };
  try {
    await api(`/trials/${trialId}/annotations`, { method: "POST", body });
  } catch (err) {
    if (err instanceof ApiError && err.status === 409 && err.field === "confirm_override") {
      askToConfirm(body);
      return;
    }
    showFieldError(form, err instanceof ApiError ? err : new ApiError(0, String(err), "form"));
    return;
  }
  status.textContent = "saved";
  await renderHistory();
  const next = await nextUnannotated();
  if (next) location.href = `/trials/${next.id}${location.search}`;
  else status.textContent = `saved · no unannotated ${trial.source} trials left`;
}

function onKey(ev) {
  const inNote = ev.target === form.note;
  if (inNote) {
    if (ev.key === "Escape") form.note.blur();
    return;
  }
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  const k = ev.key.toLowerCase();
  if (k === "s") setRadio("outcome", "success");
  else if (k === "f") setRadio("outcome", "failure");
  else if (k === "a") setRadio("outcome", "aborted");
  else if (/^[1-9]$/.test(k)) {
    const input = form.querySelectorAll('input[name="failure_category"]')[Number(k) - 1];
    if (input && !input.disabled) input.checked = true;
  } else if (k in LANE_KEYS) setRadio("lane", LANE_KEYS[k]);
  else if (k === "n") form.note.focus();
  else if (k === "enter") {
    if (document.getElementById("override-confirm").hidden) save();
    else return; // Enter on the focused confirmation button clicks it
  }
  else return;
  ev.preventDefault();
}

async function embedViewer() {
  const host = location.hostname;
  const port = root.dataset.viewerPort;
  // viser's client connects to the ?websocket= address; its path names the trial this client replays, and a
  // short-lived ticket from the API (never our token) tells the viewer who is asking.
  const t = await api(`/trials/${trialId}/viewer-ticket`, { method: "POST" });
  const ws = `ws://${host}:${port}${t.websocket_path}`;
  const src = `http://${host}:${port}/?websocket=${encodeURIComponent(ws)}`;
  document.getElementById("viewer-frame").src = src;
  document.getElementById("viewer-link").href = src;
}

async function main() {
  const user = await startPage();
  setJsonTwin(`/trials/${trialId}`);
  const [t, meta] = await Promise.all([api(`/trials/${trialId}`), api("/meta")]);
  trial = t;
  facts(t);
  embedViewer().catch(showPageError);
  radios(document.getElementById("failure-choices"), "failure_category", meta.failure_categories, (_, i) => i + 1);
  const laneKeyOf = Object.fromEntries(Object.entries(LANE_KEYS).map(([k, v]) => [v, k]));
  radios(document.getElementById("lane-choices"), "lane", [...meta.lanes, ""], (v) => laneKeyOf[v]);
  prefill(t);
  form.addEventListener("change", syncFailureEnabled);
  form.addEventListener("submit", (ev) => { ev.preventDefault(); save(); });
  showQueuePosition().catch(showPageError);
  if (roleAtLeast(user, "annotator")) document.addEventListener("keydown", onKey);
  await Promise.all([plotTraces(t), renderHistory(),
    api(`/trials/${trialId}/lineage`).then((l) => renderLineage(document.getElementById("lineage"), l, { trial: true }))]);
  root.dataset.ready = "true";
}

main().catch(showPageError);
