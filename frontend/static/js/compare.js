// Compare two or more jobs or experiments (/compare?jobs=3,7): the config diff, loss curves by stage, success
// side by side with Fisher's and McNemar's tests, lane coverage, and one seed's traces overlaid.
import { api, apiUrl, el, pct, readQuery, setJsonTwin, showPageError, startPage, writeQuery } from "./api.js";

const root = document.getElementById("compare-root");
const form = document.getElementById("compare-form");
const COLORS = ["#1f4e9c", "#e8791e", "#2a7a2a", "#b03030", "#7a3fb0", "#208a8a", "#8a6d20", "#555"];
const color = (i) => COLORS[i % COLORS.length];
const fmt = (v) => (v === null || v === undefined ? "–" : typeof v === "object" ? JSON.stringify(v) : String(v));
const pValue = (p) => (p < 0.001 ? p.toExponential(1) : p.toFixed(3));

function renderSides(data) {
  document.getElementById("compare-sides").replaceChildren(...data.sides.map((s, i) => el("li", {},
    el("span", { class: "swatch", style: `background:${color(i)}` }), " ",
    el("a", { href: s.kind === "job" ? `/jobs/${s.id}` : `/experiments/${s.id}` }, s.label))));
}

function renderDiff(data) {
  document.getElementById("config-same").textContent =
    `${data.config_same} keys have the same value on every side; ${data.config_diff.length} differ.`;
  document.querySelector("#config-diff thead").replaceChildren(el("tr", {}, el("th", {}, "key"),
    ...data.sides.map((s) => el("th", {}, s.label))));
  document.querySelector("#config-diff tbody").replaceChildren(...data.config_diff.map((d) =>
    el("tr", { dataset: { key: d.key } }, el("td", { class: "mono" }, d.key),
      ...d.values.map((v) => el("td", { class: "mono" }, fmt(v))))));
}

// one panel per stage, stacked, each with its own x axis (a stage's steps restart at 0)
function plotLosses(data) {
  const div = document.getElementById("loss-compare");
  const stages = [...new Set(data.losses.map((c) => c.stage))];
  // a side without curves says why: its training stages were reused from another job (whose page has them)
  const note = document.getElementById("loss-notes");
  note.replaceChildren(...data.sides.map((s, i) => [s, i]).filter(([s, i]) => s.reused.length
    && !data.losses.some((c) => c.side === i)).map(([s]) => el("li", { dataset: { side: s.id } },
    `${s.label}: no loss curves, it reused ${s.reused.join(", ")} from `,
    s.from_job ? el("a", { href: `/jobs/${s.from_job}` }, `job ${s.from_job}`) : "its source job",
    ", which trained them (compare that job for its curves).")));
  if (!stages.length) {
    div.textContent = note.children.length ? "" : "No loss curves: the sides are not jobs, or reported none yet.";
    return;
  }
  // the legend above the panels: below them it sat on the last x axis's title
  const layout = { height: 220 * stages.length + 60, margin: { t: 10, r: 10, b: 40, l: 60 },
    legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom" },
    grid: { rows: stages.length, columns: 1, pattern: "independent", roworder: "top to bottom" } };
  const traces = data.losses.map((c) => {
    const n = stages.indexOf(c.stage) + 1;
    return { name: `${data.sides[c.side].label} · ${c.stage} ${c.key}`, x: c.x, y: c.y, mode: "lines",
      xaxis: n === 1 ? "x" : `x${n}`, yaxis: n === 1 ? "y" : `y${n}`,
      line: { color: color(c.side), dash: c.key === "loss" ? "solid" : "dot" } };
  });
  stages.forEach((stage, i) => {
    const positive = data.losses.filter((c) => c.stage === stage).every((c) => c.y.every((v) => v > 0));
    layout[i ? `xaxis${i + 1}` : "xaxis"] = { title: { text: `${stage} step` } };
    layout[i ? `yaxis${i + 1}` : "yaxis"] = { title: { text: "loss" }, type: positive ? "log" : "linear" };
  });
  div.textContent = "";
  Plotly.newPlot(div, traces, layout, { displaylogo: false, responsive: true });
}

function renderSuccess(data) {
  document.querySelector("#success-table thead").replaceChildren(el("tr", {}, el("th", {}, "task"),
    ...data.groups.map((g) => el("th", { style: `border-top: 3px solid ${color(g.side)}` }, g.label))));
  document.querySelector("#success-table tbody").replaceChildren(...data.success.map((row) =>
    el("tr", { dataset: { task: row.task } }, el("th", {}, row.task), ...row.cells.map((c) => el("td", {},
      el("div", { class: "kn" }, `${c.k}/${c.n}`), el("div", { class: "rate" }, pct(c.rate)),
      el("div", { class: "ci" }, c.n ? `[${pct(c.ci_low)}, ${pct(c.ci_high)}]` : ""),
      c.aborted ? el("div", { class: "hint" }, `${c.aborted} aborted`) : "")))));
  const label = (i) => data.groups[i].label;
  document.querySelector("#tests-table tbody").replaceChildren(...(data.tests.length ? data.tests.map((t) =>
    el("tr", { dataset: { task: t.task, a: t.a, b: t.b } }, el("td", {}, t.task), el("td", {}, label(t.a)),
      el("td", {}, label(t.b)), el("td", { class: "fisher-p" }, pValue(t.fisher_p)),
      el("td", {}, t.mcnemar ? t.mcnemar.n : "none shared"),
      el("td", {}, t.mcnemar ? `${t.mcnemar.only_a} / ${t.mcnemar.only_b}` : "–"),
      el("td", { class: "mcnemar-p" }, t.mcnemar ? pValue(t.mcnemar.p_value) : "–")))
    : [el("tr", {}, el("td", { colspan: 7, class: "empty" }, "No task has trials on two sides yet."))]));
}

function renderLanes(data, lanes) {
  const names = [...lanes, "none"];
  document.querySelector("#lane-table thead").replaceChildren(el("tr", {}, el("th", {}, "group"), el("th", {}, "task"),
    el("th", {}, "n"), ...names.map((l) => el("th", {}, l.replaceAll("_", " "))), el("th", {}, "lanes used")));
  document.querySelector("#lane-table tbody").replaceChildren(...data.lanes.map((r) => el("tr", {},
    el("td", {}, data.groups[r.group].label), el("td", {}, r.task), el("td", {}, r.n),
    ...names.map((l) => el("td", {}, r.lanes[l] || 0)),
    el("td", {}, `${lanes.filter((l) => r.lanes[l]).length} of ${lanes.length}`))));
}

async function plotPair(data, index) {
  const div = document.getElementById("pair-plot");
  const pair = data.paired_seeds[index];
  const ids = pair.trials.map((id, g) => [id, g]).filter(([id]) => id !== null).slice(0, 2);
  const wanted = ["sigma", "mode", "fx", "fy", "fz"];
  const series = await Promise.all(ids.map(async ([id]) => {
    const t = await api(`/trials/${id}`);
    const have = wanted.filter((c) => t.channels.some((ch) => ch.channel === c));
    return have.length ? api(`/trials/${id}/traces`, { params: { channels: have.join(","), points: 1500 } }) : {};
  }));
  const traces = [];
  series.forEach((s, j) => {
    const [id, g] = ids[j];
    const name = `${data.groups[g].label} (trial ${id})`;
    const line = { color: color(data.groups[g].side) };
    if (s.sigma) traces.push({ name: `${name} σ`, x: s.sigma.t, y: s.sigma.values, yaxis: "y", line });
    if (s.mode) traces.push({ name: `${name} mode`, x: s.mode.t, y: s.mode.values, yaxis: "y2", line: { ...line, shape: "hv" } });
    for (const ch of ["fx", "fy", "fz"]) {
      if (s[ch]) traces.push({ name: `${name} ${ch}`, x: s[ch].t, y: s[ch].values, yaxis: "y3", visible: ch === "fx" ? true : "legendonly",
        line: { ...line, dash: ch === "fx" ? "solid" : "dot" } });
    }
  });
  await Plotly.newPlot(div, traces, { // the legend above the plot: below it, it sat on the t (s) axis title
    height: 560, margin: { t: 20, r: 20, b: 40, l: 60 }, legend: { orientation: "h", x: 0, y: 1.02, yanchor: "bottom" },
    grid: { rows: 3, columns: 1, pattern: "coupled", roworder: "top to bottom" }, xaxis: { title: { text: "t (s)" } },
    yaxis: { title: { text: "σ" }, domain: [0.62, 1] },
    yaxis2: { title: { text: "mode" }, domain: [0.42, 0.56], tickvals: [0, 1], ticktext: ["l", "h"], range: [-0.2, 1.2] },
    yaxis3: { title: { text: "wrench (N)" }, domain: [0, 0.36] },
  }, { displaylogo: false, responsive: true });
  div.dataset.seed = pair.seed;
}

function setUpPairs(data) {
  const select = document.getElementById("pair-seed");
  const div = document.getElementById("pair-plot");
  if (!data.paired_seeds.length) {
    select.replaceChildren();
    div.replaceChildren(el("p", { class: "hint" }, "No seed was run on two sides."));
    return Promise.resolve();
  }
  select.replaceChildren(...data.paired_seeds.map((p, i) => el("option", { value: i }, `${p.task} · seed ${p.seed}`)));
  select.onchange = () => plotPair(data, Number(select.value)).catch(showPageError);
  return plotPair(data, 0);
}

function setExportLinks(query) {
  // the session cookie authenticates these plain links (downloads cannot send the bearer header)
  for (const a of document.querySelectorAll("a[data-compare-table]")) {
    a.href = apiUrl("/compare/export", { ...query, table: a.dataset.compareTable, format: a.dataset.format });
  }
}

async function load(query) {
  setJsonTwin("/compare", query);
  setExportLinks(query);
  const [data, meta] = await Promise.all([api("/compare", { params: query }), api("/meta")]);
  renderSides(data);
  renderDiff(data);
  plotLosses(data);
  renderSuccess(data);
  renderLanes(data, meta.lanes);
  await setUpPairs(data);
}

// A comparison needs two sides: with fewer, say so in place of the (empty) tables, not as an error banner.
function loadOrExplain(query) {
  const ids = (text) => text.split(",").filter((x) => x.trim());
  const n = new Set(ids(query.jobs)).size + new Set(ids(query.experiments)).size;
  const body = document.getElementById("compare-body");
  const hint = document.getElementById("compare-need-two");
  body.hidden = n < 2;
  hint.hidden = n >= 2;
  if (n >= 2) return load(query);
  hint.textContent = `A comparison needs two or more sides; this names ${n === 1 ? "one" : "none"}. `
    + "Add another job or experiment above (e.g. Jobs 3,7 or Experiments 1,2), or both kinds together.";
  setJsonTwin("/compare", query);
  return Promise.resolve();
}

async function main() {
  await startPage();
  const query = { jobs: readQuery().jobs || "", experiments: readQuery().experiments || "" };
  form.jobs.value = query.jobs;
  form.experiments.value = query.experiments;
  form.addEventListener("submit", (ev) => {
    ev.preventDefault();
    const q = { jobs: form.jobs.value.replaceAll(" ", ""), experiments: form.experiments.value.replaceAll(" ", "") };
    writeQuery(q);
    root.dataset.ready = "false";
    loadOrExplain(q).then(() => { root.dataset.ready = "true"; }).catch(showPageError);
  });
  if (query.jobs || query.experiments) await loadOrExplain(query);
  root.dataset.ready = "true";
}

main().catch(showPageError);
