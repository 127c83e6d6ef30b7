// Trials browser: filters, sorting and pagination, all kept in the URL.
import { api, el, fillSelect, methodLabels, readQuery, setExportLinks, setJsonTwin, showPageError, startPage, writeQuery } from "./api.js";

const PAGE = 50;
const form = document.getElementById("trial-filters");
const FIELDS = ["experiment_id", "task", "method", "source", "outcome", "annotated", "lane", "job_id", "sort"];
let offset = 0;

function state() {
  const s = Object.fromEntries(FIELDS.map((f) => [f, form[f].value]));
  if (s.sort === "-id") delete s.sort;
  if (offset) s.offset = offset;
  return s;
}

function row(t) {
  return el("tr", { dataset: { trialId: t.id } },
    el("td", {}, el("a", { href: `/trials/${t.id}` }, t.id)), el("td", {}, t.task), el("td", {}, t.method),
    el("td", {}, t.source), el("td", { class: `outcome-${t.eff_outcome}` }, t.eff_outcome),
    el("td", {}, t.eff_failure_category || ""), el("td", {}, t.eff_lane || "–"),
    el("td", {}, `${t.duration_s.toFixed(1)} s`), el("td", {}, t.annotation_count),
    el("td", {}, t.job_id ? el("a", { href: `/jobs/${t.job_id}` }, t.job_id) : ""));
}

async function load() {
  const s = state();
  writeQuery(s);
  const params = { ...s, limit: PAGE, offset };
  setJsonTwin("/trials", params);
  const { offset: _o, ...filters } = s;
  setExportLinks("/trials/export", filters);
  try {
    const page = await api("/trials", { params });
    document.querySelector("#trial-table tbody").replaceChildren(...page.items.map(row));
    const last = Math.min(offset + page.items.length, page.total);
    document.getElementById("page-info").textContent = page.total ? `${offset + 1}–${last} of ${page.total}` : "no trials";
    document.getElementById("prev").disabled = offset === 0;
    document.getElementById("next").disabled = last >= page.total;
  } catch (err) {
    showPageError(err);
  }
}

async function main() {
  await startPage();
  const [meta, exps] = await Promise.all([api("/meta"), api("/experiments", { params: { limit: 500 } })]);
  fillSelect(form.experiment_id, exps.items.map((e) => String(e.id)),
    { labels: Object.fromEntries(exps.items.map((e) => [String(e.id), e.name])) });
  fillSelect(form.task, meta.tasks);
  fillSelect(form.method, meta.methods, { labels: methodLabels(meta) });
  fillSelect(form.source, meta.sources);
  fillSelect(form.outcome, meta.outcomes);
  fillSelect(form.lane, meta.lanes);
  const q = readQuery();
  for (const f of FIELDS) if (q[f] !== undefined) form[f].value = q[f];
  offset = Number(q.offset || 0);
  form.addEventListener("change", () => { offset = 0; load(); });
  form.addEventListener("submit", (ev) => { ev.preventDefault(); offset = 0; load(); });
  document.getElementById("prev").addEventListener("click", () => { offset = Math.max(0, offset - PAGE); load(); });
  document.getElementById("next").addEventListener("click", () => { offset += PAGE; load(); });
  await load();
}

main().catch(showPageError);
