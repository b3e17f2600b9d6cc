// The service's REST API, with the bearer token when the service wants one.
// The token is kept in this tab's sessionStorage only: it is sent as a header, never put in a URL.

const TOKEN_KEY = "recovery-console-token";

export class ApiError extends Error {
  constructor(status, message, detail) {
    super(message);
    this.status = status;
    this.detail = detail;
  }
}

export class Api {
  constructor() {
    this.token = sessionStorage.getItem(TOKEN_KEY) || "";
  }

  setToken(token) {
    this.token = token.trim();
    sessionStorage.setItem(TOKEN_KEY, this.token);
  }

  headers(extra = {}) {
    const headers = { ...extra };
    if (this.token) headers.Authorization = `Bearer ${this.token}`;
    return headers;
  }

  async request(method, path, body) {
    const init = { method, headers: this.headers() };
    if (body !== undefined) {
      init.headers["Content-Type"] = "application/json";
      init.body = JSON.stringify(body);
    }
    const response = await fetch(path, init);
    if (!response.ok) throw await errorOf(response);
    return response;
  }

  async json(method, path, body) {
    return (await this.request(method, path, body)).json();
  }

  async blob(path) {
    const response = await this.request("GET", path);
    return { blob: await response.blob(), filename: filenameOf(response) };
  }
}

async function errorOf(response) {
  // Every error of the service is {"error": message, "detail": ...} (gcs.api.models.ErrorOut).
  let message = `HTTP ${response.status}`;
  let detail = null;
  try {
    const body = await response.json();
    message = body.error || message;
    detail = body.detail ?? null;
  } catch {
    // not JSON: keep the status
  }
  return new ApiError(response.status, message, detail);
}

function filenameOf(response) {
  const disposition = response.headers.get("Content-Disposition") || "";
  const match = /filename="([^"]+)"/.exec(disposition);
  return match ? match[1] : null;
}
