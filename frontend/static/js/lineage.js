// The lineage chain of a trial or a job: trial → job → stages → checkpoints (sha256) → demo dataset hash → commit,
// from GET /trials/{id}/lineage or GET /jobs/{id}/lineage. Each link is an <li data-link="..."> so that a test
// (and a reader) can find it; hashes show their first 12 characters, the whole one on hover.
import { API, el, token } from "./api.js";

const short = (sha) => (sha ? sha.slice(0, 12) : "–");

function link(kind, label, ...body) {
  return el("li", { class: "lineage-link", dataset: { link: kind } }, el("span", { class: "lineage-kind" }, label),
    el("div", { class: "lineage-body" }, ...body));
}

function checkpointsOf(stage) {
  if (!stage.checkpoints.length) return el("span", { class: "hint" }, stage.status === "skipped" ? "skipped" : "no checkpoint");
  const final = stage.checkpoints[stage.checkpoints.length - 1];
  const href = `${API}/checkpoints/${final.id}/file?token=${encodeURIComponent(token())}`;
  return el("span", {}, el("a", { class: "mono", href, title: final.sha256, dataset: { sha256: final.sha256 } },
    short(final.sha256)), final.step != null ? ` step ${final.step}` : "",
  stage.checkpoints.length > 1 ? el("span", { class: "hint" }, ` (newest of ${stage.checkpoints.length})`) : "");
}

export function renderLineage(container, lineage, { trial } = {}) {
  const job = trial ? lineage.job : lineage;
  const items = [];
  if (trial) {
    items.push(link("trial", "trial", `${lineage.trial_id} · ${lineage.source}${lineage.seed != null ? ` · seed ${lineage.seed}` : ""}`));
    if (!job) {
      const reported = Object.entries(lineage.reported || {});
      items.push(link("job", "job", el("span", { class: "hint" }, "uploaded without a job")));
      if (reported.length) items.push(link("reported", "recorded by the trial", reported.map(([k, v]) => `${k} ${v}`).join(" · ")));
      container.replaceChildren(el("ol", { class: "lineage" }, ...items));
      return;
    }
  }
  items.push(link("job", "job", el("a", { href: `/jobs/${job.job_id}` }, job.job_id),
    ` · ${job.method} · ${job.task} · ${job.preset}${job.overrides.length ? ` · ${job.overrides.join(" ")}` : ""} · seed ${job.seed}`));
  items.push(link("stages", "stages → checkpoints", el("ul", { class: "lineage-stages" }, ...job.stages.map((s) =>
    el("li", { dataset: { stage: s.name } }, el("b", {}, s.name), " ", checkpointsOf(s))))));
  const demos = job.demos;
  items.push(link("demos", "demo dataset", demos && demos.sha256
    ? el("span", {}, el("span", { class: "mono", title: demos.sha256, dataset: { sha256: demos.sha256 } }, short(demos.sha256)),
      demos.episodes != null ? ` · ${demos.episodes} episode${demos.episodes === 1 ? "" : "s"}` : "", demos.source ? ` · from ${demos.source}` : "")
    : el("span", { class: "hint" }, "not recorded (no demos stage run by this job)")));
  items.push(link("commit", "commit", job.commits.length
    ? el("span", { class: "mono", title: job.commits.join(", ") }, job.commits.map(short).join(", "))
    : el("span", { class: "hint" }, "not recorded")));
  container.replaceChildren(el("ol", { class: "lineage" }, ...items));
}
