// Jobs: the list with live status (server-sent events) and the launch form, whose choices come
// from /meta and whose config keys come from /meta/config for the chosen preset.
import { api, clearFieldErrors, el, events, fillSelect, methodLabels, pct, roleAtLeast, setJsonTwin, showFieldError,
  showPageError, startPage, streamOpened, when } from "./api.js";

const form = document.getElementById("job-form");
const rows = new Map(); // job id -> <tr>

function jobRow(j) {
  return el("tr", { dataset: { jobId: j.id, status: j.status } },
    el("td", {}, el("a", { href: `/jobs/${j.id}` }, j.id)), el("td", {}, j.task), el("td", {}, j.method),
    el("td", {}, j.preset), el("td", { class: "stages" }, stagesView(j)),
    el("td", { class: "status" }, el("span", { class: `badge status-${j.status}` }, j.status)),
    el("td", { class: "progress-cell" }, pct(j.progress)), el("td", { class: "message" }, j.message),
    el("td", {}, when(j.created_at)));
}

// The stages a job runs, and apart from them those it reused from its source job (from_job): an eval-only job
// does not read "demos → … → eval" as if it had run them all.
function stagesView(j) {
  const reused = j.stages.filter((s) => s.status === "reused").map((s) => s.name);
  const ran = j.stages.filter((s) => s.status !== "reused").map((s) => s.name);
  if (!reused.length) return ran.join(" → ");
  const source = j.from_job ? el("a", { href: `/jobs/${j.from_job}` }, `job ${j.from_job}`) : "its source job";
  return [el("span", { class: "runs" }, ran.join(" → ")), " ",
    el("span", { class: "reused", title: "read-only from the source job's run folder, not run again" },
      "(reused from ", source, `: ${reused.join(", ")})`)];
}

function updateRow(ev) {
  const tr = rows.get(ev.id);
  if (!tr) return false;
  tr.dataset.status = ev.status;
  tr.querySelector(".status").replaceChildren(el("span", { class: `badge status-${ev.status}` }, ev.status));
  tr.querySelector(".progress-cell").textContent = pct(ev.progress);
  tr.querySelector(".message").textContent = ev.message;
  return true;
}

async function loadJobs() {
  const page = await api("/jobs", { params: { limit: 100 } });
  const body = document.querySelector("#job-table tbody");
  rows.clear();
  body.replaceChildren(...page.items.map((j) => {
    const tr = jobRow(j);
    rows.set(j.id, tr);
    return tr;
  }));
}

function listenForChanges() {
  const source = events();
  source.addEventListener("job", async (msg) => {
    if (!updateRow(JSON.parse(msg.data))) await loadJobs(); // a job this list has not seen yet
  });
  return streamOpened(source);
}

async function showConfigKeys() {
  const preview = document.getElementById("config-preview");
  try {
    const cfg = await api("/meta/config", { params: { preset: form.preset.value } });
    const lines = Object.entries(cfg.keys).map(([k, v]) => `${k}=${JSON.stringify(v)}`);
    preview.textContent = lines.join("\n");
  } catch (err) {
    preview.textContent = err.message;
  }
}

function formBody() {
  return {
    task: form.task.value,
    method: form.method.value,
    preset: form.preset.value,
    stages: [...form.querySelectorAll('input[name="stages"]:checked')].map((i) => i.value),
    overrides: [
      ...form.overrides.value.split("\n").map((s) => s.trim()).filter(Boolean),
      // an existing episode dataset (e.g. from `fardp import lerobot`) replaces the simulated demos
      ...(form.demos_dataset.value.trim() ? [`demos.dataset=${form.demos_dataset.value.trim()}`] : []),
    ],
    seed: form.seed.value === "" ? 0 : Number(form.seed.value),
    experiment_id: form.experiment_id.value ? Number(form.experiment_id.value) : null,
    from_job: form.from_job.value === "" ? null : Number(form.from_job.value),
    queue: form.queue.value.trim() || null,
  };
}

// "Clone and edit" (a job page's link, /jobs?clone=ID): the form takes that job's task, method, preset,
// overrides, stages (those it ran, not those it reused), seed and experiment; from_job is offered, not set
async function fillFromJob(jobId) {
  const job = await api(`/jobs/${jobId}`);
  form.task.value = job.task;
  form.method.value = job.method;
  if (![...form.preset.options].some((o) => o.value === job.preset)) {
    form.preset.append(el("option", { value: job.preset }, job.preset));
  }
  form.preset.value = job.preset;
  const dataset = job.overrides.find((o) => o.startsWith("demos.dataset="));
  form.demos_dataset.value = dataset ? dataset.slice("demos.dataset=".length) : "";
  form.overrides.value = job.overrides.filter((o) => o !== dataset).join("\n");
  const ran = job.stages.filter((s) => s.status !== "reused").map((s) => s.name);
  for (const box of form.querySelectorAll('input[name="stages"]')) box.checked = ran.includes(box.value);
  form.seed.value = job.seed;
  form.experiment_id.value = job.experiment_id == null ? "" : String(job.experiment_id);
  form.from_job.value = job.from_job == null ? "" : String(job.from_job);
  const link = document.getElementById("clone-link");
  link.textContent = `#${job.id}`;
  link.href = `/jobs/${job.id}`;
  document.getElementById("use-source").onclick = () => { form.from_job.value = String(job.id); };
  document.getElementById("clone-note").hidden = false;
}

async function launch(ev) {
  ev.preventDefault();
  clearFieldErrors(form);
  try {
    const job = await api("/jobs", { method: "POST", body: formBody() });
    location.href = `/jobs/${job.id}`;
  } catch (err) {
    showFieldError(form, err);
  }
}

async function setUpForm() {
  const [meta, exps] = await Promise.all([api("/meta"), api("/experiments", { params: { limit: 500 } })]);
  fillSelect(form.task, meta.tasks, { keepFirst: false });
  fillSelect(form.method, meta.methods, { keepFirst: false, labels: methodLabels(meta) });
  if (meta.methods.includes(meta.default_method)) form.method.value = meta.default_method;  // the method this lab is about
  fillSelect(form.preset, meta.presets, { keepFirst: false });
  form.preset.value = meta.presets.includes("tiny") ? "tiny" : meta.presets[0];
  fillSelect(form.experiment_id, exps.items.map((e) => String(e.id)),
    { labels: Object.fromEntries(exps.items.map((e) => [String(e.id), e.name])) });
  document.getElementById("stage-choices").replaceChildren(...meta.stages.map((s) =>
    el("label", {}, el("input", { type: "checkbox", name: "stages", value: s, checked: true }), ` ${s} `)));
  form.preset.addEventListener("change", showConfigKeys);
  form.addEventListener("submit", launch);
  const clone = new URLSearchParams(location.search).get("clone");
  if (clone) await fillFromJob(clone);
  await showConfigKeys();
}

async function main() {
  const user = await startPage();
  setJsonTwin("/jobs", { limit: 100 });
  await listenForChanges(); // the stream first: a change made while the list loads still arrives
  await loadJobs();
  if (roleAtLeast(user, "annotator")) await setUpForm();
  document.body.dataset.ready = "true";
}

main().catch(showPageError);
