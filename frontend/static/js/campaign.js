// One campaign: the live state of every cell (queued / training at its step / evaluating k of n / done), its
// tables per block (rows and columns as the docs order them, Wilson 95%), the verdict of each claim, and the
// download of every per-trial row. Everything comes from /campaigns/{name}; nothing is computed here.
import { api, apiUrl, el, setJsonTwin, showPageError, startPage } from "./api.js";

const root = document.getElementById("campaign-root");
const name = root.dataset.campaign;
const path = `/campaigns/${encodeURIComponent(name)}`;

function ci(c) {
  return c.ci ? ` [${(100 * c.ci[0]).toFixed(0)}–${(100 * c.ci[1]).toFixed(0)}%]` : "";
}

function renderTables(data) {
  const box = document.getElementById("campaign-tables");
  box.replaceChildren(...data.tables.map((t) => el("section", { class: "campaign-table", id: `table-${t.block}-${t.id}`,
    dataset: { table: t.id, block: t.block } },
  el("h3", {}, `${t.title} `, el("span", { class: "badge" }, `${t.block} block`)),
  el("table", { class: "grid results" },
    el("thead", {}, el("tr", {}, el("th", {}, "row"), data.tasks.map((x) => el("th", { title: x.name }, x.label)))),
    el("tbody", {}, t.rows.map((r) => el("tr", { dataset: { row: r.row } }, el("th", { scope: "row", title: r.row }, r.label),
      data.tasks.map((x) => {
        const c = r.cells[x.name];
        if (!c.n) return el("td", { class: "empty", dataset: { task: x.name } }, "–");
        return el("td", { dataset: { task: x.name, k: c.k, n: c.n }, title: `training seeds ${c.train_seeds.join(", ")}` },
          el("span", { class: "kn" }, `${c.k}/${c.n}`), el("span", { class: "ci" }, ci(c)));
      }))))))));
  if (!data.tables.length) box.append(el("p", { class: "hint" }, "No finished trials yet."));
}

function renderVerdicts(data) {
  document.getElementById("campaign-verdicts").replaceChildren(...data.blocks.map((b) => el("section", {},
    el("h3", {}, `${b.block} block`),
    el("ul", { class: "verdicts" }, b.verdicts.map((v) => el("li", { dataset: { verdict: v.verdict } },
      el("strong", { class: `verdict verdict-${v.verdict.replace(" ", "-")}` }, v.verdict.toUpperCase()), ` ${v.claim}`,
      v.effect || v.detail ? el("div", { class: "hint" }, [v.effect, v.detail].filter(Boolean).join("; ")) : null,
      v.verdict === "undecided" && v.n_needed ? el("div", { class: "hint" }, `needs about ${v.n_needed} trials per cell`) : null))),
    b.replicates.length ? el("p", { class: "hint" }, `${b.replicates.length} cell(s) pool several trained networks`) : null)));
}

// The comparisons as a forest plot: a claim per line, a marker per block at its difference (points) with the
// interval the verdict used (over training seeds where it has one), zero and the declared margin drawn.
function renderClaimsPlot(data) {
  const div = document.getElementById("campaign-claims-plot");
  const blocks = data.blocks.map((b) => ({ block: b.block, vs: b.verdicts.filter((v) => v.difference !== null && v.difference !== undefined) }))
    .filter((b) => b.vs.length);
  if (!blocks.length) { div.hidden = true; return; }
  div.hidden = false;
  const centre = (v) => 100 * (v.seed_ci ? v.seed_difference : v.difference);
  const interval = (v) => v.seed_ci || v.ci;
  const traces = blocks.map((b) => ({
    type: "scatter", mode: "markers", name: `${b.block} block`, y: b.vs.map((v) => v.claim), x: b.vs.map(centre),
    error_x: { type: "data", symmetric: false, array: b.vs.map((v) => 100 * interval(v)[1] - centre(v)),
      arrayminus: b.vs.map((v) => centre(v) - 100 * interval(v)[0]) },
    text: b.vs.map((v) => `${v.verdict}${v.seed_ci ? " (interval over training seeds)" : ""}`),
    hovertemplate: "%{y}<br>%{x:+.1f} points: %{text}<extra>%{fullData.name}</extra>",
  }));
  const margin = data.blocks.flatMap((b) => b.verdicts).map((v) => v.margin).find((m) => m);
  const line = (x, dash) => ({ type: "line", xref: "x", yref: "paper", x0: x, x1: x, y0: 0, y1: 1, line: { dash, width: 1 } });
  const shapes = [line(0, "solid"), ...(margin ? [line(-100 * margin, "dot"), line(100 * margin, "dot")] : [])];
  Plotly.newPlot(div, traces, {
    height: 80 + 36 * new Set(blocks.flatMap((b) => b.vs.map((v) => v.claim))).size, shapes,
    margin: { t: 10, r: 10, b: 40, l: 10 }, xaxis: { title: { text: "difference A − B (points)" }, zeroline: false },
    yaxis: { autorange: "reversed", automargin: true }, legend: { orientation: "h" },
  }, { displaylogo: false, responsive: true });
}

// The part of the spec the last submission ran (`campaign submit --rows/--tasks/--train-seeds`); the other cells
// wait for a submission that names them.
function scopeLine(scope) {
  const parts = [["rows", "rows"], ["tasks", "tasks"], ["train_seeds", "training seeds"]]
    .filter(([key]) => scope && scope[key] && scope[key].length)
    .map(([key, label]) => `${label} ${scope[key].join(", ")}`);
  return parts.length ? `The last submission ran a part of the spec: ${parts.join("; ")}. The other cells wait for a submission that names them.` : "";
}

function renderCells(st) {
  const scope = document.getElementById("campaign-scope");
  scope.textContent = scopeLine(st.scope);
  scope.hidden = !scope.textContent;
  document.getElementById("campaign-status").textContent = st.status;
  document.getElementById("campaign-counts").textContent = `${st.cells.length} cells: `
    + Object.entries(st.counts).map(([k, n]) => `${n} ${k}`).join(", ") + `; ${st.jobs} jobs`;
  document.querySelector("#campaign-cells tbody").replaceChildren(...st.cells.map((c) => el("tr",
    { dataset: { row: c.row, task: c.task, state: c.state } }, el("td", {}, c.row), el("td", {}, c.task),
    el("td", {}, String(c.train_seed)), el("td", {}, c.block), el("td", {}, el("span", { class: `badge status-${c.state}` }, c.state)),
    el("td", {}, c.state === "evaluating" ? `${c.trials} of ${c.of}` : (c.detail || `${c.trials} of ${c.of}`)))));
  document.getElementById("campaign-results").href = `/results?experiment_id=${st.experiment_id}`;
  document.getElementById("campaign-compare").href = `/compare?experiments=${st.experiment_id}`;
}

async function refresh() {
  const [st, tables, verdicts] = await Promise.all([api(path), api(`${path}/tables`), api(`${path}/verdicts`)]);
  renderCells(st);
  renderTables(tables);
  renderVerdicts(verdicts);
  renderClaimsPlot(verdicts);
  if (st.status === "running") setTimeout(() => refresh().catch(showPageError), 5000);  // live cells
}

async function act(what) {
  await api(`${path}/${what}`, { method: "POST" });
  await refresh();
}

async function main() {
  await startPage();
  setJsonTwin(path);
  document.getElementById("campaign-trials").href = apiUrl(`${path}/trials.jsonl`);
  document.getElementById("campaign-pause").addEventListener("click", () => act("pause").catch(showPageError));
  document.getElementById("campaign-resume").addEventListener("click", () => act("resume").catch(showPageError));
  await refresh();
}

main().catch(showPageError);
