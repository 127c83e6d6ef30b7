// The one fetch helper every page uses: the token, JSON in and out, errors that keep the server's
// message and the field it names, the signed-in user and what their role may do.

const TOKEN_KEY = "fardp_token";
const ROLES = ["viewer", "annotator", "admin"];
export const API = "/api/v1";

export class ApiError extends Error {
  constructor(status, detail, field, errors) {
    super(detail);
    this.status = status;
    this.detail = detail;
    this.field = field || null;
    this.errors = Array.isArray(errors) ? errors : null; // e.g. every bad override, each naming its key
  }
}

export function token() {
  return localStorage.getItem(TOKEN_KEY);
}

export function setToken(value) {
  if (value) {
    localStorage.setItem(TOKEN_KEY, value);
  } else {
    localStorage.removeItem(TOKEN_KEY);
  }
}

// GET with `params` (empty values dropped), or another method with a JSON `body`.
export async function api(path, { method = "GET", body, params } = {}) {
  const url = new URL(API + path, location.origin);
  for (const [k, v] of Object.entries(params || {})) {
    if (v !== undefined && v !== null && v !== "") url.searchParams.set(k, v);
  }
  const headers = { Accept: "application/json" };
  const t = token();
  if (t) headers.Authorization = `Bearer ${t}`;
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(url, { method, headers, body: body === undefined ? undefined : JSON.stringify(body) });
  const data = res.status === 204 ? null : await res.json().catch(() => null);
  if (!res.ok) {
    if (res.status === 401) goToLogin();
    throw new ApiError(res.status, (data && data.detail) || `${res.status} ${res.statusText}`, data && data.field,
      data && data.errors);
  }
  return data;
}

export function apiUrl(path, params = {}) {
  const url = new URL(API + path, location.origin);
  for (const [k, v] of Object.entries(params)) {
    if (v !== undefined && v !== null && v !== "") url.searchParams.set(k, v);
  }
  return url.pathname + url.search;
}

// An EventSource cannot send headers, so the token goes in the query (the API accepts ?token=).
// The stream reconnects by itself and resumes after the last event it got (the server reads Last-Event-ID).
export function events(params = {}) {
  return new EventSource(apiUrl("/events", { ...params, token: token() }));
}

// Resolves once the stream is open: its starting point is then fixed on the server, so a page that fetches
// its state after this misses no change between the fetch and the stream. A stream that does not open in
// `ms` (a buffering proxy, say) does not hold the page up.
export function streamOpened(source, ms = 3000) {
  return new Promise((resolve) => {
    source.addEventListener("open", resolve, { once: true });
    setTimeout(resolve, ms);
  });
}

function goToLogin() {
  if (location.pathname !== "/login") {
    location.href = `/login?next=${encodeURIComponent(location.pathname + location.search)}`;
  }
}

// The session cookie (HttpOnly, set by the API) is what authenticates the links the browser opens itself:
// the JSON twin, the CSV and JSON downloads. Each page renews it, and it answers with the signed-in user.
export async function startSession() {
  return (await api("/session", { method: "POST" })).user;
}

async function signOut() {
  await api("/session", { method: "DELETE" }).catch(() => null);
  setToken(null);
  goToLogin();
}

export function roleAtLeast(user, role) {
  return ROLES.indexOf(user.role) >= ROLES.indexOf(role);
}

// Hide what the role may not do, rather than offering it and failing with 403.
export function applyRole(user, root = document) {
  for (const el of root.querySelectorAll("[data-min-role]")) {
    el.hidden = !roleAtLeast(user, el.dataset.minRole);
  }
  for (const el of root.querySelectorAll("[data-max-role]")) {
    el.hidden = ROLES.indexOf(user.role) > ROLES.indexOf(el.dataset.maxRole);
  }
}

// Every page but the login page starts here: the user (or a redirect to sign in), the header.
export async function startPage() {
  if (!token()) {
    goToLogin();
    throw new Error("not signed in");
  }
  const user = await startSession();
  const box = document.getElementById("user-box");
  box.replaceChildren(el("span", { class: "who" }, `${user.name} (${user.role})`), " ",
    el("button", { type: "button", class: "link", onclick: signOut }, "sign out"));
  applyRole(user);
  return user;
}

export function setJsonTwin(path, params = {}) {
  document.getElementById("json-twin").href = apiUrl(path, params);
}

// The page's download buttons (#export-csv, #export-json): plain links to an export endpoint (same
// filters as the page), authenticated by the session cookie, answered as attachments.
export function setExportLinks(path, params = {}) {
  for (const format of ["csv", "json"]) {
    const link = document.getElementById(`export-${format}`);
    if (link) link.href = apiUrl(path, { ...params, format });
  }
}

export function showPageError(err) {
  const box = document.getElementById("page-error");
  box.textContent = err instanceof ApiError ? `${err.status}: ${err.detail}` : String(err);
  box.hidden = false;
}

// el("a", {href: "/x", class: "y"}, "text", child): a small DOM builder, text is never parsed as HTML.
export function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on")) node.addEventListener(k.slice(2), v);
    else if (k === "dataset") Object.assign(node.dataset, v);
    else node.setAttribute(k, v === true ? "" : v);
  }
  for (const c of children.flat()) {
    if (c !== undefined && c !== null) node.append(c instanceof Node ? c : String(c));
  }
  return node;
}

export function fillSelect(select, values, { keepFirst = true, labels = {} } = {}) {
  // keep the template's fixed choices ("all", "none") and the current choice
  const current = select.value;
  const first = keepFirst ? [...select.options].filter((o) => o.value === "" || o.value === "none") : [];
  select.replaceChildren(...first, ...values.map((v) => el("option", { value: v }, labels[v] || v)));
  if ([...select.options].some((o) => o.value === current)) select.value = current;
}

// method name -> the label the results tables give it (/meta's method_info, from the method registry)
export function methodLabels(meta) {
  return Object.fromEntries(Object.entries(meta.method_info || {}).map(([m, info]) => [m, info.label]));
}

// Page state lives in the URL so that a link can be shared.
export function readQuery() {
  return Object.fromEntries(new URLSearchParams(location.search));
}

export function writeQuery(state) {
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(state)) if (v !== undefined && v !== null && v !== "") q.set(k, v);
  const s = q.toString();
  history.replaceState(null, "", s ? `?${s}` : location.pathname);
}

// Field errors: the server names the field ("stages[1]", "body.seed", "overrides"); show the
// message next to the form field it belongs to, or under the form when no field matches.
export function showFieldError(form, err) {
  clearFieldErrors(form);
  const field = err instanceof ApiError && err.field ? err.field.replace(/^body\./, "").split(/[.[]/)[0] : "form";
  const slot = form.querySelector(`[data-error-for="${field}"]`) || form.querySelector('[data-error-for="form"]');
  const keyed = err instanceof ApiError && err.errors && err.errors.every((e) => e.key && e.msg);
  if (keyed) { // one line per problem, each naming its key
    slot.replaceChildren(el("ul", { class: "errors" }, ...err.errors.map((e) => el("li", { dataset: { key: e.key } }, e.msg))));
  } else {
    slot.textContent = err instanceof ApiError ? err.detail : String(err);
  }
  const input = form.querySelector(`[name="${field}"]`);
  if (input) input.setAttribute("aria-invalid", "true");
  return slot;
}

export function clearFieldErrors(form) {
  for (const slot of form.querySelectorAll("[data-error-for]")) slot.textContent = "";
  for (const input of form.querySelectorAll("[aria-invalid]")) input.removeAttribute("aria-invalid");
}

export const pct = (x) => (x === null || x === undefined ? "–" : `${(100 * x).toFixed(1)}%`);
export const when = (iso) => (iso ? new Date(iso).toLocaleString() : "");

// A success count where the work is shown (a job, a grid cell): "3/5 · 60% [23–88%]" with the Wilson 95%
// interval, and the aborted trials named, never dropped silently. `r`: {k, n, rate, ci_low, ci_high, aborted}.
export function successBadge(r) {
  if (!r) return el("span", { class: "success empty" }, "no trials yet");
  const ci = r.n ? ` [${(100 * r.ci_low).toFixed(0)}–${(100 * r.ci_high).toFixed(0)}%]` : "";
  return el("span", { class: "success", title: "successes / trials that ended, Wilson 95% interval",
    dataset: { k: r.k, n: r.n, aborted: r.aborted } },
  el("span", { class: "kn" }, `${r.k}/${r.n}`), r.n ? ` · ${pct(r.rate)}` : "", el("span", { class: "ci" }, ci),
  r.aborted ? el("span", { class: "aborted" }, ` · ${r.aborted} aborted, not counted`) : "");
}
