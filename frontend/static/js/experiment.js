// One experiment: its grid as a table (method, task) × override set, each cell its job's live status; the
// launch button queues one job per cell.
import { api, el, events, pct, setJsonTwin, showPageError, startPage, streamOpened, successBadge, when } from "./api.js";

const root = document.getElementById("experiment-root");
const experimentId = Number(root.dataset.experimentId);
let timer = null;

function cellView(c) {
  if (!c.job_id) return el("span", { class: "empty" }, "not launched");
  return el("span", {}, el("a", { href: `/jobs/${c.job_id}` }, `job ${c.job_id}`), " ",
    el("span", { class: `badge status-${c.status}` }, c.status), " ", el("span", { class: "hint" }, pct(c.progress)),
    c.result ? el("div", { class: "cell-result" }, successBadge(c.result)) : "");
}

function renderGrid(exp, g) {
  const sets = exp.grid ? exp.grid.override_sets : [];
  document.querySelector("#grid-table thead").replaceChildren(el("tr", {}, el("th", {}, "method"), el("th", {}, "task"),
    ...sets.map((s, i) => el("th", {}, `#${i + 1} `, el("code", {}, s.join(" ") || "preset")))));
  const rows = new Map();
  for (const c of g.cells) {
    const key = `${c.method}|${c.task}`;
    if (!rows.has(key)) rows.set(key, el("tr", { dataset: { method: c.method, task: c.task } }, el("th", {}, c.method), el("td", {}, c.task)));
    rows.get(key).append(el("td", { class: "grid-cell", dataset: { jobId: c.job_id ?? "", status: c.status ?? "" } }, cellView(c)));
  }
  document.querySelector("#grid-table tbody").replaceChildren(...rows.values());
  document.getElementById("grid-counts").textContent = exp.grid
    ? `${g.cells.length} cells: ${Object.entries(g.counts).map(([k, n]) => `${n} ${k}`).join(", ")}`
    : "This experiment has no grid: jobs are moved into it from their pages.";
  document.getElementById("other-jobs-card").hidden = !g.other_jobs.length;
  document.getElementById("other-jobs").replaceChildren(...g.other_jobs.map((id) =>
    el("li", {}, el("a", { href: `/jobs/${id}` }, `job ${id}`))));
  const ids = [...g.cells.map((c) => c.job_id).filter(Boolean), ...g.other_jobs];
  document.getElementById("experiment-compare").href = `/compare?jobs=${ids.join(",")}`;
  document.getElementById("launch").hidden = !exp.grid || !!g.launched_at;
}

async function refresh() {
  const [exp, g] = await Promise.all([api(`/experiments/${experimentId}`), api(`/experiments/${experimentId}/grid`)]);
  document.getElementById("experiment-name").textContent = exp.name;
  document.getElementById("experiment-description").textContent = exp.description;
  const facts = [["created", when(exp.created_at)], ["launched", when(exp.launched_at) || "–"]];
  if (exp.grid) {
    facts.push(["preset", exp.grid.preset], ["trials per cell", exp.grid.trials], ["seed block", exp.grid.seed_block],
      ["stages", exp.grid.stages.join(" → ")]);
  }
  document.getElementById("experiment-facts").replaceChildren(...facts.flatMap(([k, v]) => [el("dt", {}, k), el("dd", {}, v)]));
  renderGrid(exp, g);
  root.dataset.launched = g.launched_at ? "true" : "false";
}

async function launch() {
  const slot = root.querySelector('[data-error-for="action"]');
  slot.textContent = "";
  try {
    await api(`/experiments/${experimentId}/launch`, { method: "POST" });
    await refresh();
  } catch (err) {
    slot.textContent = err.detail || String(err);
  }
}

async function main() {
  await startPage();
  setJsonTwin(`/experiments/${experimentId}/grid`);
  document.getElementById("experiment-results").href = `/results?experiment_id=${experimentId}`;
  document.getElementById("experiment-trials").href = `/trials?experiment_id=${experimentId}`;
  document.getElementById("launch").addEventListener("click", launch);
  const source = events();
  source.addEventListener("job", () => { // coalesce a burst of job events into one refresh
    clearTimeout(timer);
    timer = setTimeout(() => refresh().catch(showPageError), 200);
  });
  await streamOpened(source);
  await refresh();
  root.dataset.ready = "true";
}

main().catch(showPageError);
