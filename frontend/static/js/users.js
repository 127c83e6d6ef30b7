// Users and tokens (admin): create a user with a first token, issue more tokens, revoke them, change a role.
// Every action is the API's (POST /users, POST /users/{id}/tokens, DELETE /tokens/{id}, PATCH /users/{id}),
// whose service functions fardp-lab token uses too, so the page and the CLI follow the same role rules.
import { api, clearFieldErrors, el, roleAtLeast, setJsonTwin, showFieldError, showPageError, startPage, when } from "./api.js";

const root = document.getElementById("users-root");
const form = document.getElementById("user-form");
const ROLES = ["viewer", "annotator", "admin"];

function showIssued(issued) {
  document.getElementById("issued-user").textContent = `${issued.user.name} (${issued.user.role})`;
  document.getElementById("issued-token").textContent = issued.token;
  document.getElementById("issued").hidden = false;
}

function tokenList(tokens) {
  if (!tokens.length) return el("span", { class: "hint" }, "none");
  return el("ul", { class: "tokens" }, ...tokens.map((t) => el("li", { dataset: { tokenId: t.id, revoked: !!t.revoked_at } },
    el("code", {}, `${t.prefix}…`), t.label ? ` ${t.label}` : "", ` · ${when(t.created_at)}`,
    t.revoked_at ? el("span", { class: "badge status-cancelled" }, `revoked ${when(t.revoked_at)}`)
      : el("button", { type: "button", class: "secondary revoke", onclick: () => act(() => api(`/tokens/${t.id}`, { method: "DELETE" })) }, "Revoke"))));
}

function userRow(u, tokens) {
  const role = el("select", { class: "role", "aria-label": `role of ${u.name}` },
    ...ROLES.map((r) => el("option", { value: r, selected: r === u.role }, r)));
  const label = el("input", { type: "text", class: "label", placeholder: "label (e.g. laptop)", maxlength: 100, size: 14 });
  const error = el("span", { class: "field-error" });
  return el("tr", { dataset: { userId: u.id, name: u.name, role: u.role } },
    el("td", {}, u.id), el("td", {}, u.name),
    el("td", {}, role, " ", el("button", { type: "button", class: "secondary change-role",
      onclick: () => act(() => api(`/users/${u.id}`, { method: "PATCH", body: { role: role.value } }), error) }, "Change role")),
    el("td", {}, when(u.created_at)), el("td", {}, tokenList(tokens)),
    el("td", {}, label, " ", el("button", { type: "button", class: "issue",
      onclick: () => act(async () => showIssued(await api(`/users/${u.id}/tokens`, { method: "POST", body: { label: label.value } })), error) },
    "Issue token"), error));
}

async function refresh() {
  const users = await api("/users");
  const tokens = await Promise.all(users.map((u) => api(`/users/${u.id}/tokens`)));
  document.querySelector("#user-table tbody").replaceChildren(...users.map((u, i) => userRow(u, tokens[i])));
}

// An action, then the table again; a refusal (the last admin, say) is shown on the row, not as a page error.
async function act(fn, slot) {
  if (slot) slot.textContent = "";
  try {
    await fn();
  } catch (err) {
    if (slot) slot.textContent = err.detail || String(err);
    else showPageError(err);
    return;
  }
  await refresh();
}

async function create(ev) {
  ev.preventDefault();
  clearFieldErrors(form);
  try {
    showIssued(await api("/users", { method: "POST", body: { name: form.name.value.trim(), role: form.role.value } }));
    form.reset();
    await refresh();
  } catch (err) {
    showFieldError(form, err);
  }
}

async function main() {
  const user = await startPage();
  setJsonTwin("/users");
  if (roleAtLeast(user, "admin")) {
    form.addEventListener("submit", create);
    await refresh();
  }
  root.dataset.ready = "true";
}

main().catch(showPageError);
