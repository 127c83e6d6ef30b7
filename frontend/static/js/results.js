// Results: the paper's tables (I-III) and the pre-contact lane chart (Fig. 8), computed by the API
// from the stored trials for one source at a time.
import { api, apiUrl, el, fillSelect, pct, readQuery, setExportLinks, setJsonTwin, showPageError, startPage, writeQuery } from "./api.js";

const LANE_ORDER = ["right", "middle_right", "middle_left", "left", "none"];
const form = document.getElementById("results-filters");

function state() {
  return {
    experiment_id: form.experiment_id.value,
    source: form.source.value,
    job_id: form.job_id.value,
    annotated_only: form.annotated_only.checked ? "true" : "",
    verdict: form.verdict.value === "judged" ? "judged" : "", // as annotated is the default: no parameter
  };
}

// A cell over trials of several configs is a warning, not a result: it says so where the number is.
function mixedFlag(nKeys) {
  return el("span", { class: "mixed-flag", title: "this cell pools trials of different configs; group by config key to split it" },
    ` ⚠ mixes ${nKeys} configs`);
}

function cell(c, task) {
  if (!c || (c.n === 0 && !c.aborted)) return el("td", { class: "empty", dataset: { task } }, "–");
  const ci = c.ci ? `[${(100 * c.ci[0]).toFixed(0)}–${(100 * c.ci[1]).toFixed(0)}%]` : "";
  return el("td", { class: c.mixed_configs ? "mixed" : undefined, dataset: { task, k: c.k, n: c.n, aborted: c.aborted || 0, mixed: c.mixed_configs } },
    el("span", { class: "kn" }, `${c.k}/${c.n}`),
    el("span", { class: "rate" }, ` ${pct(c.rate)} `), el("span", { class: "ci" }, ci),
    c.aborted ? el("div", { class: "aborted", title: "stopped before the run judged them: not in k/n" },
      `${c.aborted} aborted, not counted`) : null,
    c.mixed_configs ? mixedFlag(c.config_keys.length) : null,
    c.mixed_train_seeds ? el("span", { class: "flag", title: "trials of several trained networks (training seeds "
      + c.train_seeds.join(", ") + "): group by training seed to split them" }, ` ${c.train_seeds.length} networks`) : null);
}

const groupForm = document.getElementById("group-by");
const GROUP_LABELS = { row: "row", method: "method", task: "task", experiment: "experiment", config_key: "config key",
  train_seed: "training seed", source: "source", tau: "τ" };

function groupBy() {
  return [...groupForm.querySelectorAll("input[name=group]:checked")].map((i) => i.value);
}

async function loadGroups(s) {
  const keys = groupBy();
  const table = document.getElementById("group-table");
  if (!keys.length) {
    table.tHead.replaceChildren();
    table.tBodies[0].replaceChildren(el("tr", {}, el("td", {}, "Choose at least one key to group by.")));
    return;
  }
  const params = { ...s, group_by: keys.join(",") };
  document.getElementById("groups-csv").href = apiUrl("/results/groups/export", { ...params, format: "csv" });
  document.getElementById("groups-json").href = apiUrl("/results/groups/export", { ...params, format: "json" });
  const data = await api("/results/groups", { params });
  table.tHead.replaceChildren(el("tr", {}, data.group_by.map((k) => el("th", {}, GROUP_LABELS[k] || k)),
    el("th", {}, "k/n"), el("th", {}, "success"), el("th", {}, "Wilson 95%"), el("th", {}, "configs")));
  table.tBodies[0].replaceChildren(...data.rows.map((r) => {
    const nKeys = Object.keys(r.config_keys).length;
    return el("tr", { class: r.mixed_configs ? "mixed" : undefined, dataset: { mixed: r.mixed_configs } },
      data.group_by.map((k) => {
        const v = r.group[k];
        return el("td", { class: k === "config_key" ? "mono" : undefined }, v === null || v === undefined ? "–" : v);
      }),
      el("td", { class: "kn" }, `${r.k}/${r.n}`), el("td", {}, pct(r.rate)),
      el("td", { class: "ci" }, r.n ? `[${(100 * r.ci_low).toFixed(0)}–${(100 * r.ci_high).toFixed(0)}%]` : "",
        r.aborted ? el("div", { class: "aborted" }, `${r.aborted} aborted, not counted`) : ""),
      el("td", { title: Object.entries(r.config_keys).map(([k, n]) => `${k || "no config"}: ${n}`).join("\n") },
        r.mixed_configs ? mixedFlag(nKeys) : (Object.keys(r.config_keys)[0] || "no config")));
  }));
  if (!data.rows.length) table.tBodies[0].append(el("tr", {}, el("td", {}, "No trials for this filter.")));
}

function renderTable(table, tasks, source) {
  const head = el("tr", {}, el("th", {}, "Method"), tasks.map((t) => el("th", { title: t.name }, t.label)),
    el("th", {}, "Avg."));
  const rows = table.rows.map((r) => el("tr", { dataset: { row: r.row, method: r.method } },
    el("th", { scope: "row", title: r.row === r.method ? r.row : `${r.row} (method ${r.method})` }, r.label),
    tasks.map((t) => cell(r.cells[t.name], t.name)),
    el("td", { class: "avg", title: r.pooled.n ? `pooled ${r.pooled.k}/${r.pooled.n}` : "" }, pct(r.average))));
  return el("section", { class: "card", id: `table-${table.id}`, dataset: { table: table.id } },
    el("h2", {}, `${table.title} `, el("span", { class: `badge source-${source}` }, source)),
    el("table", { class: "grid results" }, el("thead", {}, head), el("tbody", {}, rows)));
}

function renderLanes(lanes, tasks) {
  const box = document.getElementById("lane-charts");
  box.replaceChildren();
  // all divs first, then the plots: each chart is sized to its final grid cell
  const charts = [];
  for (const task of tasks) {
    const rows = lanes.filter((l) => l.task === task.name);
    if (!rows.length) continue;
    const div = el("div", { class: "chart", id: `lanes-${task.name}` });
    box.append(div);
    charts.push([div, task, rows]);
  }
  for (const [div, task, rows] of charts) {
    const traces = rows.map((r) => ({
      type: "bar", name: r.row, x: LANE_ORDER,
      y: LANE_ORDER.map((lane) => r.lanes[lane] || 0),
    }));
    Plotly.newPlot(div, traces, {
      title: { text: task.label }, barmode: "group", height: 320, margin: { t: 40, r: 10, b: 60, l: 40 },
      yaxis: { title: { text: "trials" } }, legend: { orientation: "h" },
    }, { displaylogo: false, responsive: true });
  }
  if (!box.children.length) box.append(el("p", { class: "hint" }, "No finished trials for this filter."));
}

async function load() {
  const s = state();
  writeQuery({ ...s, group_by: groupBy().join(",") });
  setJsonTwin("/results/tables", s);
  setExportLinks("/results/tables/export", s);
  document.getElementById("source-banner").textContent = `Showing ${s.source} trials only, `
    + (s.verdict === "judged" ? "as the simulator or robot judged them (annotations ignored)." : "as annotated.");
  try {
    const data = await api("/results/tables", { params: s });
    const box = document.getElementById("tables");
    box.replaceChildren(...data.tables.map((t) => renderTable(t, data.tasks, data.source)));
    if (!data.tables.length) box.append(el("p", { class: "hint" }, `No ${s.source} trials yet.`));
    const banner = document.getElementById("source-banner");
    if (data.trials) {
      banner.append(` ${data.trials} ${s.source} trial${data.trials === 1 ? "" : "s"}`,
        data.aborted ? el("span", { class: "aborted" }, `, ${data.aborted} of them aborted, not counted`) : "", ".");
    }
    renderLanes(data.lanes, data.tasks);
    await loadGroups(s);
  } catch (err) {
    showPageError(err);
  }
}

async function main() {
  await startPage();
  const q = readQuery();
  const exps = await api("/experiments", { params: { limit: 500 } });
  fillSelect(form.experiment_id, exps.items.map((e) => String(e.id)),
    { labels: Object.fromEntries(exps.items.map((e) => [String(e.id), e.name])) });
  form.experiment_id.value = q.experiment_id || "";
  form.source.value = ["real", "rehearsal"].includes(q.source) ? q.source : "sim"; // one source, never pooled
  form.annotated_only.checked = q.annotated_only === "true";
  form.job_id.value = q.job_id || "";
  form.verdict.value = q.verdict === "judged" ? "judged" : "annotated";
  if (q.group_by !== undefined) {
    const chosen = new Set(q.group_by.split(","));
    for (const box of groupForm.querySelectorAll("input[name=group]")) box.checked = chosen.has(box.value);
  }
  form.addEventListener("change", load);
  groupForm.addEventListener("change", load);
  await load();
}

main().catch(showPageError);
