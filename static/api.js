// Talking to the claydem service: JSON requests with the optional bearer token.

const TOKEN_KEY = "claydem.token";

export function getToken() {
  try {
    return sessionStorage.getItem(TOKEN_KEY) || "";
  } catch {
    return "";
  }
}

export function setToken(token) {
  try {
    if (token) sessionStorage.setItem(TOKEN_KEY, token);
    else sessionStorage.removeItem(TOKEN_KEY);
  } catch {
    // Storage may be disabled; the token then lasts only as long as the page.
  }
}

/** An HTTP error with the server's JSON body (`{error, field}`) when it sent one. */
export class ApiError extends Error {
  constructor(status, body) {
    const msg = (body && (body.error || body.message)) || `HTTP ${status}`;
    super(msg);
    this.status = status;
    this.body = body || {};
    this.field = this.body.field;
  }
}

async function request(method, path, body) {
  const headers = { Accept: "application/json" };
  const token = getToken();
  if (token) headers.Authorization = `Bearer ${token}`;
  const init = { method, headers };
  if (body !== undefined) {
    headers["Content-Type"] = "application/json";
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let data = null;
  if (text) {
    try {
      data = JSON.parse(text);
    } catch {
      data = { error: text };
    }
  }
  if (!res.ok) throw new ApiError(res.status, data);
  return { status: res.status, data };
}

export const api = {
  listJobs: (status, limit, offset) => {
    const q = new URLSearchParams();
    if (status) q.set("status", status);
    if (limit) q.set("limit", String(limit));
    if (offset) q.set("offset", String(offset));
    const qs = q.toString();
    return request("GET", `/api/jobs${qs ? `?${qs}` : ""}`).then((r) => r.data);
  },
  getJob: (id) => request("GET", `/api/jobs/${encodeURIComponent(id)}`).then((r) => r.data),
  getResult: (id) => request("GET", `/api/jobs/${encodeURIComponent(id)}/result`).then((r) => r.data),
  submit: (spec) => request("POST", "/api/jobs", spec),
  cancel: (id) => request("POST", `/api/jobs/${encodeURIComponent(id)}/cancel`),
  remove: (id) => request("DELETE", `/api/jobs/${encodeURIComponent(id)}`),
  predict: (params) => {
    const q = new URLSearchParams();
    for (const [k, v] of Object.entries(params)) {
      if (v !== undefined && v !== null && v !== "") q.set(k, String(v));
    }
    return request("GET", `/api/predict?${q}`).then((r) => r.data);
  },
  resultUrl: (id) => `/api/jobs/${encodeURIComponent(id)}/result`,
  csvUrl: (id) => `/api/jobs/${encodeURIComponent(id)}/curve.csv`,
  eventsUrl: (id) => `/api/jobs/${encodeURIComponent(id)}/events`,
};
