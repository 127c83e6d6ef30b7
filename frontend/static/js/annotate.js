// The annotation queue: unannotated real trials, oldest first, filtered in the URL; each link carries the
// filters so that "Save & next" on the trial page walks this same queue.
import { api, el, fillSelect, methodLabels, readQuery, setJsonTwin, showPageError, startPage, when, writeQuery } from "./api.js";

const form = document.getElementById("queue-filters");
const FILTERS = ["task", "method", "experiment_id"];

export function queueQuery(state) {
  const q = new URLSearchParams({ queue: "1" });
  for (const k of FILTERS) if (state[k]) q.set(k, state[k]);
  return q.toString();
}

async function load() {
  const state = Object.fromEntries(FILTERS.map((k) => [k, form[k].value]));
  writeQuery(state);
  setJsonTwin("/annotations/queue", { ...state, limit: 100 });
  const page = await api("/annotations/queue", { params: { ...state, limit: 100 } });
  const query = queueQuery(state);
  document.querySelector("#queue-table tbody").replaceChildren(...page.items.map((t) =>
    el("tr", { dataset: { trialId: t.id } }, el("td", {}, el("a", { href: `/trials/${t.id}?${query}` }, t.id)),
      el("td", {}, t.task), el("td", {}, t.method), el("td", {}, t.seed ?? "–"),
      el("td", {}, [t.outcome, t.failure_category].filter(Boolean).join(" · ")), el("td", {}, t.abort_reason || "–"),
      el("td", {}, `${t.duration_s.toFixed(1)} s`), el("td", {}, when(t.created_at)))));
  document.getElementById("queue-total").textContent = page.total
    ? `${page.total} unannotated real trial${page.total === 1 ? "" : "s"}` : "Nothing to annotate.";
  const start = document.getElementById("queue-start");
  start.hidden = !page.items.length;
  if (page.items.length) start.href = `/trials/${page.items[0].id}?${query}`;
}

async function main() {
  await startPage();
  const [meta, exps] = await Promise.all([api("/meta"), api("/experiments", { params: { limit: 500 } })]);
  fillSelect(form.task, meta.tasks);
  fillSelect(form.method, meta.methods, { labels: methodLabels(meta) });
  fillSelect(form.experiment_id, exps.items.map((e) => String(e.id)),
    { labels: Object.fromEntries(exps.items.map((e) => [String(e.id), e.name])) });
  const q = readQuery();
  for (const k of FILTERS) if (q[k]) form[k].value = q[k];
  form.addEventListener("change", () => load().catch(showPageError));
  await load();
  document.body.dataset.ready = "true";
}

main().catch(showPageError);
