// Sign in: check the token against /me, keep it in this browser, go back where the user was.
import { ApiError, setToken, showFieldError, startSession } from "./api.js";

const form = document.getElementById("login-form");
form.addEventListener("submit", async (ev) => {
  ev.preventDefault();
  setToken(form.token.value.trim());
  try {
    await startSession(); // checks the token and sets the session cookie
  } catch (err) {
    setToken(null);
    showFieldError(form, err instanceof ApiError ? new ApiError(err.status, err.detail, "token") : err);
    return;
  }
  const next = new URLSearchParams(location.search).get("next");
  location.href = next && next.startsWith("/") ? next : "/results";
});
document.getElementById("json-twin").href = "/api/v1/me";
