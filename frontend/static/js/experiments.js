// Experiments: the list, and the form that creates one with its grid (methods × tasks × override sets).
import { api, clearFieldErrors, el, fillSelect, roleAtLeast, setJsonTwin, showFieldError, showPageError, startPage,
  when } from "./api.js";

const form = document.getElementById("experiment-form");

function gridSummary(g) {
  if (!g) return "–";
  return `${g.methods.length} methods × ${g.tasks.length} tasks × ${g.override_sets.length} override sets, `
    + `${g.trials} trials per cell (${g.seed_block})`;
}

async function loadExperiments() {
  const page = await api("/experiments", { params: { limit: 100 } });
  document.querySelector("#experiment-table tbody").replaceChildren(...page.items.map((e) =>
    el("tr", { dataset: { experimentId: e.id } }, el("td", {}, el("a", { href: `/experiments/${e.id}` }, e.id)),
      el("td", {}, e.name), el("td", {}, gridSummary(e.grid)), el("td", {}, when(e.launched_at) || "–"),
      el("td", {}, when(e.created_at)))));
}

function checkboxes(box, name, values, checked) {
  box.replaceChildren(...values.map((v) => el("label", {},
    el("input", { type: "checkbox", name, value: v, checked: checked(v) }), ` ${v} `)));
}

const checkedValues = (name) => [...form.querySelectorAll(`input[name="${name}"]:checked`)].map((i) => i.value);

// one set per line, "a=1; b=2"; a line "-" is the preset as it is; no line at all: one set, the preset
function overrideSets(text) {
  const lines = text.split("\n").map((l) => l.trim()).filter(Boolean);
  const sets = lines.map((l) => (l === "-" ? [] : l.split(";").map((s) => s.trim()).filter(Boolean)));
  return sets.length ? sets : [[]];
}

function formBody() {
  return {
    name: form.name.value.trim(),
    description: form.description.value,
    grid: {
      methods: checkedValues("methods"), tasks: checkedValues("tasks"),
      override_sets: overrideSets(form.override_sets.value),
      trials: Number(form.trials.value || 0), seed_block: form.seed_block.value, preset: form.preset.value,
      stages: checkedValues("stages"),
    },
  };
}

async function create(ev) {
  ev.preventDefault();
  clearFieldErrors(form);
  try {
    const exp = await api("/experiments", { method: "POST", body: formBody() });
    location.href = `/experiments/${exp.id}`;
  } catch (err) {
    showFieldError(form, err);
  }
}

async function setUpForm() {
  const meta = await api("/meta");
  checkboxes(document.getElementById("method-choices"), "methods", meta.methods, (m) => m === "fardp");
  checkboxes(document.getElementById("task-choices"), "tasks", meta.tasks, () => false);
  checkboxes(document.getElementById("grid-stage-choices"), "stages", meta.stages, () => true);
  fillSelect(form.seed_block, meta.seed_blocks, { keepFirst: false });
  fillSelect(form.preset, meta.presets, { keepFirst: false });
  form.preset.value = meta.presets.includes("tiny") ? "tiny" : meta.presets[0];
  form.addEventListener("submit", create);
}

async function main() {
  const user = await startPage();
  setJsonTwin("/experiments", { limit: 100 });
  await loadExperiments();
  if (roleAtLeast(user, "annotator")) await setUpForm();
  document.body.dataset.ready = "true";
}

main().catch(showPageError);
