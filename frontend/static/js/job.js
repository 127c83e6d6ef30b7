// One job: live progress (server-sent events), loss curves, log tail, checkpoints, cancel and retry.
import { API, api, clearFieldErrors, el, events, fillSelect, pct, roleAtLeast, setJsonTwin, showPageError, startPage,
  streamOpened, successBadge, token, when } from "./api.js";
import { renderLineage } from "./lineage.js";

const root = document.getElementById("job-root");
const jobId = Number(root.dataset.jobId);
const FINAL = ["succeeded", "failed", "cancelled", "lost"];
let refreshing = null;
let again = false; // an event came during the refresh in flight

// The job's eval outcome where the work is: k/n of its trials (as annotated) with the Wilson 95% interval.
let evalResult = null;

function renderJob(j) {
  root.dataset.status = j.status;
  const badge = document.getElementById("job-status");
  badge.textContent = j.status;
  badge.className = `badge status-${j.status}`;
  const experiment = j.experiment_id ? el("a", { href: `/experiments/${j.experiment_id}` }, j.experiment_id) : "–";
  const facts = [["launched by", j.launched_by || "–"], ["experiment", experiment], ["task", j.task], ["method", j.method], ["preset", j.preset], ["overrides", j.overrides.join(" ") || "–"],
    ["seed", j.seed], ["eval result", successBadge(evalResult)], ["attempt", j.attempt], ["queue", queueFact(j)],
    ["worker", j.worker || "–"], ["stage", j.current_stage || "–"],
    ["created", when(j.created_at)], ["started", when(j.started_at)], ["finished", when(j.finished_at)]];
  document.getElementById("job-facts").replaceChildren(...facts.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
  document.getElementById("job-progress-bar").style.width = `${(100 * j.progress).toFixed(1)}%`;
  document.getElementById("job-message").textContent = `${pct(j.progress)} · ${j.message}`;
  document.querySelector("#stage-table tbody").replaceChildren(...j.stages.map((s) => el("tr", { dataset: { stage: s.name } },
    el("td", {}, s.name), el("td", { class: "stage-status" }, stageBadge(s)),
    el("td", {}, s.queue || "–"), el("td", { class: "stage-host" }, s.host || "–"),
    el("td", {}, pct(s.progress)), el("td", { class: "stage-threads" }, stageThreads(s, j.metrics_history || [])),
    el("td", {}, when(s.started_at)), el("td", {}, when(s.finished_at)))));
  document.getElementById("log-tail").textContent = j.log_tail || "";
  document.getElementById("job-error").textContent = j.error || "none";
  document.getElementById("cancel").disabled = FINAL.includes(j.status);
  document.getElementById("retry").disabled = !["queued", "failed", "cancelled", "lost"].includes(j.status);
  plotLosses(j.metrics_history || [], j);
}

// The queue the job waits on; a queued job whose queue no live worker serves says so instead of waiting silently
function queueFact(j) {
  if (!j.queue) return "–";
  if (j.status === "queued" && j.queue_served === false) {
    return el("span", { id: "queue-unserved", class: "badge status-failed" },
      `${j.queue}: no live worker serves this queue (start one with fardp-lab worker --queues ${j.queue})`);
  }
  return j.queue;
}

// A stage with nothing to do for the method (stage 2 of a baseline) is "skipped", with its reason; rows written
// before that status existed say "succeeded" with result.skipped.
function stageBadge(s) {
  const skipped = s.status === "skipped" || (s.status === "succeeded" && s.result && s.result.skipped);
  const status = skipped ? "skipped" : s.status;
  return el("span", { class: `badge status-${status}`, title: skipped && s.result ? s.result.reason || "" : "" }, status);
}

// The threads a stage ran with: a finished stage's provenance says; a running one's latest metrics do.
function stageThreads(s, history) {
  const ran = s.result && s.result.provenance ? s.result.provenance.threads : null;
  if (ran != null) return String(ran);
  const last = history.filter((m) => m.stage === s.name && m.threads != null).pop();
  return last ? String(last.threads) : "–";
}

// One curve per (stage, loss key): metrics_history entries look like {stage, step, loss, loss_l, ...}.
function plotLosses(history, j) {
  const curves = new Map();
  history.forEach((m, i) => {
    for (const [k, v] of Object.entries(m)) {
      if (!k.startsWith("loss") || typeof v !== "number") continue;
      const name = `${m.stage || "?"} ${k}`;
      if (!curves.has(name)) curves.set(name, { name, x: [], y: [], mode: "lines" });
      curves.get(name).x.push(m.step ?? i);
      curves.get(name).y.push(v);
    }
  });
  const div = document.getElementById("loss-plot");
  if (!curves.size) {
    div.replaceChildren(noLossReason(j));
    return;
  }
  if (!div.dataset.plotted) div.textContent = "";
  div.dataset.plotted = "true";
  // log scale unless some loss is not positive (stage 2's uncertainty-weighted loss can go negative)
  const positive = [...curves.values()].every((c) => c.y.every((v) => v > 0));
  Plotly.react(div, [...curves.values()], {
    height: 320, margin: { t: 10, r: 10, b: 40, l: 60 }, xaxis: { title: { text: "step" } },
    // the legend above the plot: below it, it sat on the x axis's title
    yaxis: { title: { text: "loss" }, type: positive ? "log" : "linear" },
    legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom" },
  }, { displaylogo: false, responsive: true });
}

// Why there is no curve: the stages that train were reused from the source job (their curves are there), or none
// reported a loss yet.
function noLossReason(j) {
  const reused = j.stages.filter((s) => s.status === "reused").map((s) => s.name);
  if (!reused.length) return "No loss reported yet.";
  const source = j.from_job ? el("a", { href: `/jobs/${j.from_job}` }, `job ${j.from_job}`) : "its source job";
  return el("span", { class: "no-loss reused" }, `No loss curves here: ${reused.join(", ")} were reused from `, source,
    ", which trained them (its loss curves are on its page).");
}

async function renderCheckpoints() {
  const items = await api(`/jobs/${jobId}/checkpoints`);
  document.querySelector("#checkpoint-table tbody").replaceChildren(...items.map((c) => el("tr", {},
    el("td", {}, c.id), el("td", {}, c.stage), el("td", {}, `${(c.size_bytes / 1024).toFixed(1)} KiB`),
    el("td", { class: "mono" }, c.sha256.slice(0, 12)), el("td", {}, when(c.created_at)),
    el("td", {}, el("a", { href: `${API}/checkpoints/${c.id}/file?token=${encodeURIComponent(token())}` }, "download")))));
}

async function refresh() {
  const [j, summary] = await Promise.all([api(`/jobs/${jobId}`), api("/results/summary", { params: { job_id: jobId } })]);
  // a job's trials are of its one method and task (rates of several: "its results" link has them apart)
  const mine = summary.rates.filter((r) => r.n || r.aborted);
  evalResult = mine.length === 1 ? mine[0] : null;
  renderJob(j);
  await renderCheckpoints();
  renderLineage(document.getElementById("lineage"), await api(`/jobs/${jobId}/lineage`));
  return j;
}

// Events arrive up to a few per second; coalesce them into one refresh at a time. An event that
// arrives while a refresh is in flight may describe a change that refresh already missed (the job's
// last one, say), so it earns one more refresh when the current one ends: never dropped.
function scheduleRefresh() {
  if (refreshing) {
    again = true;
    return refreshing;
  }
  again = false;
  refreshing = refresh().catch(showPageError).finally(() => {
    refreshing = null;
    if (again) scheduleRefresh();
  });
  return refreshing;
}

async function act(action) {
  const box = root.querySelector(".actions");
  clearFieldErrors(box);
  try {
    renderJob(await api(`/jobs/${jobId}/${action}`, { method: "POST" }));
  } catch (err) {
    box.querySelector('[data-error-for="action"]').textContent = err.detail || String(err);
  }
}

async function move() {
  const slot = document.querySelector('[data-error-for="move"]');
  slot.textContent = "";
  const value = document.getElementById("move-experiment").value;
  try {
    renderJob(await api(`/jobs/${jobId}/move`, { method: "POST", body: { experiment_id: value ? Number(value) : null } }));
  } catch (err) {
    slot.textContent = err.detail || String(err);
  }
}

async function setUpMove(j) {
  const exps = await api("/experiments", { params: { limit: 500 } });
  const select = document.getElementById("move-experiment");
  fillSelect(select, exps.items.map((e) => String(e.id)),
    { labels: Object.fromEntries(exps.items.map((e) => [String(e.id), e.name])) });
  select.value = j.experiment_id ? String(j.experiment_id) : "";
  document.getElementById("move").addEventListener("click", move);
}

async function main() {
  const user = await startPage();
  setJsonTwin(`/jobs/${jobId}`);
  document.getElementById("job-trials").href = `/trials?job_id=${jobId}`;
  // the launch form, pre-filled with this job's task, method, preset, overrides and stages (jobs.js)
  document.getElementById("clone").href = `/jobs?clone=${jobId}`;
  document.getElementById("job-results").href = `/results?job_id=${jobId}`;
  // a link, not a fetch: the browser streams the archive to disk (the token rides in the query, as for checkpoints)
  document.getElementById("run-download").href = `${API}/jobs/${jobId}/run.tar.gz?token=${encodeURIComponent(token())}`;
  document.getElementById("compare-with").addEventListener("submit", () => { // -> /compare?jobs=this,others
    const others = document.getElementById("compare-others").value.split(",").map((s) => s.trim()).filter(Boolean);
    document.getElementById("compare-jobs").value = [jobId, ...others].join(",");
  });
  const confirmBox = document.getElementById("cancel-confirm");
  document.getElementById("cancel").addEventListener("click", () => { // ask first: a cancel stops a running stage
    confirmBox.hidden = false;
    document.getElementById("cancel-no").focus();
  });
  document.getElementById("cancel-yes").addEventListener("click", () => { confirmBox.hidden = true; act("cancel"); });
  document.getElementById("cancel-no").addEventListener("click", () => { confirmBox.hidden = true; });
  document.getElementById("retry").addEventListener("click", () => act("retry"));
  const source = events({ job_id: jobId });
  source.addEventListener("job", scheduleRefresh);
  source.addEventListener("trial", scheduleRefresh);
  await streamOpened(source); // before the first fetch, so that no change falls between the two
  await scheduleRefresh();
  if (roleAtLeast(user, "annotator")) await setUpMove(await api(`/jobs/${jobId}`));
  root.dataset.ready = "true";
}

main().catch(showPageError);
