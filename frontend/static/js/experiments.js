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

// one set per line, "a=1; b=2"; a line "-" is the preset as it is; no line at all: one set, the preset.
// setLines[i]: the textarea line (from 1) set i came from, so that an error names the line the user wrote.
let setLines = [];
function overrideSets(text) {
  const lines = text.split("\n").map((l, i) => [l.trim(), i + 1]).filter(([l]) => l);
  setLines = lines.map(([, n]) => n);
  const sets = lines.map(([l]) => (l === "-" ? [] : l.split(";").map((s) => s.trim()).filter(Boolean)));
  return sets.length ? sets : [[]];
}

// Every bad override set, each under the line it came from ("line 3: stage1.optim.lr=-1 must be > 0").
function showSetErrors(err) {
  const slot = form.querySelector('[data-error-for="grid"]');
  const line = (set) => setLines[set] ?? set + 1;
  slot.replaceChildren(el("ul", { class: "errors" }, ...err.errors.map((e) =>
    el("li", { dataset: { line: line(e.set), key: e.key } }, `line ${line(e.set)}: ${e.msg}`))));
  form.override_sets.setAttribute("aria-invalid", "true");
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
    if (err.field === "grid.override_sets" && err.errors && err.errors.every((e) => Number.isInteger(e.set))) {
      clearFieldErrors(form);
      showSetErrors(err);
    } else {
      showFieldError(form, err);
    }
  }
}

async function setUpForm() {
  const meta = await api("/meta");
  checkboxes(document.getElementById("method-choices"), "methods", meta.methods, (m) => m === meta.default_method);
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
