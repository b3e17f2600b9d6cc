// The console: wires the stream, the map, the timeline, the tables and the actions together.
// One stream (GET /events?live=true) brings everything live: telemetry snapshots of every vehicle, execution
// updates of the active plan, and the stored events (plans, uploads, captures...). Nothing polls the vehicles.
// window.recoveryConsole exposes the render hook and its timings to the browser tests and the bench.
// Several mothers (the config's mother_system_ids): each is drawn as a mother in her colour (MotherPalette), her
// route read from her autopilot, and the timeline's "now" is the clock of the first fresh one.

import { Api } from "./api.js";
import { MapView } from "./map_view.js";
import { MotherPalette } from "./mothers.js";
import { ExecutionTable, EventLogView } from "./panels.js";
import { EventStream } from "./stream.js";
import { Timeline } from "./timeline.js";

const RENDER_TIMES_KEPT = 2000;
const PLAN_SETTLE_MS = 250; // plan events replayed on connection: only the newest is loaded
const UNRECOVERED_UAV_COLOUR = "#455a64";

const $ = (id) => document.getElementById(id);

class ConsoleApp {
  constructor(config) {
    this.config = config;
    this.api = new Api();
    this.palette = new MotherPalette(config);
    this.map = new MapView($("map"), config, this.palette);
    this.timeline = new Timeline($("timeline"));
    this.table = new ExecutionTable({
      body: document.querySelector("#execution-table tbody"),
      note: $("execution-note"),
      motherHeading: $("mother-heading"),
      mothersTable: $("mothers-table"),
      mothersBody: document.querySelector("#mothers-table tbody"),
    });
    this.log = new EventLogView($("event-log"));
    this.stream = new EventStream(this.api, "events?live=true", (kind, envelope) => this.onEvent(kind, envelope), (state, detail) => this.onStatus(state, detail));
    this.record = null; // the plan record shown
    this.pinned = false; // chosen in the list: newer plans do not replace it
    this.liveRoutes = new Map(); // mother system id -> {route, origin}, as read from her autopilot
    this.planColours = new Map(); // the shown plan's mothers' colours (MotherPalette.planColours)
    this.planTimer = null;
    this.renderTimes = [];
    this.executionTimes = [];
    this.telemetryCount = 0;
    this.lastMotherUtcS = null;
    this.busy = false;
    this.uploadedPlans = new Set(); // from the upload events: only these have an upload record to read
  }

  start() {
    this.bindActions();
    if (this.config.token_required && !this.api.token) {
      this.onStatus("unauthorized");
      return;
    }
    this.connect();
  }

  connect() {
    $("token-form").hidden = !this.config.token_required;
    this.stream.start();
    this.refreshPlanList(true);
    this.loadRoute();
  }

  askForToken(why) {
    $("token-form").hidden = false;
    $("token-input").focus();
    this.message(why, "error");
  }

  bindActions() {
    $("token-form").addEventListener("submit", (event) => {
      event.preventDefault();
      this.api.setToken($("token-input").value);
      $("token-input").value = "";
      this.message("");
      this.stream.restart();
      this.refreshPlanList(true);
      this.loadRoute();
    });
    $("plan-button").addEventListener("click", () => this.act("plan", () => this.makePlan(null)));
    $("replan-button").addEventListener("click", () => this.act("replan", () => this.makePlan(this.record?.id ?? null)));
    $("upload-button").addEventListener("click", () => this.act("upload", () => this.upload(false)));
    $("start-button").addEventListener("click", () => this.act("start", () => this.upload(true)));
    $("fit-button").addEventListener("click", () => this.map.fit());
    $("plan-select").addEventListener("change", (event) => {
      if (event.target.value) this.loadPlan(event.target.value, true);
    });
    for (const button of document.querySelectorAll("[data-plot]")) {
      button.addEventListener("click", () => this.viewPlot(button.dataset.plot));
    }
    $("mission-view").addEventListener("click", () => this.viewMission(false));
    $("mission-download").addEventListener("click", () => this.viewMission(true));
  }

  // ------------------------------------------------------------ the stream

  onStatus(state, detail) {
    const status = $("stream-status");
    status.dataset.state = state;
    status.textContent = { live: "live", connecting: "connecting…", reconnecting: "reconnecting…", unauthorized: "token needed", error: `stream: ${detail}` }[state] ?? state;
    if (state === "unauthorized") {
      this.askForToken(this.api.token ? "the API refused the token: enter RECOVERY_API_TOKEN" : "this service needs its API token (RECOVERY_API_TOKEN)");
    }
  }

  onEvent(kind, envelope) {
    if (kind === "telemetry") return this.applyTelemetry(envelope.data);
    if (kind === "execution") return this.applyExecution(envelope.data);
    this.log.add(envelope);
    const data = envelope.data || {};
    if ((kind === "plan" || kind === "replan") && data.plan_id) {
      this.schedulePlan(data.plan_id);
    } else if (kind === "mother_route_change") {
      this.loadRoute();
    } else if (kind === "upload" && data.plan_id) {
      this.uploadedPlans.add(data.plan_id);
      if (data.plan_id === this.record?.id) this.showUploadOf(data.plan_id);
    }
  }

  // One telemetry snapshot: every vehicle. The time to apply it, and to the end of the frame that shows it,
  // is recorded (renderTimes) for the bench and the tests.
  applyTelemetry(data) {
    const startedMs = performance.now();
    this.map.updateVehicles(data.vehicles);
    this.lastMotherUtcS = this.motherClockUtcS(data.vehicles) ?? this.lastMotherUtcS;
    const epoch = this.record?.epoch_utc_s ?? null;
    this.timeline.setNow(epoch !== null && this.lastMotherUtcS !== null ? this.lastMotherUtcS - epoch : null);
    const fresh = data.vehicles.filter((v) => !v.stale).length;
    $("vehicle-count").textContent = `${data.vehicles.length} vehicles, ${data.vehicles.length - fresh} stale`;
    this.telemetryCount += 1;
    const handledMs = performance.now() - startedMs;
    requestAnimationFrame(() =>
      setTimeout(() => {
        this.renderTimes.push({ vehicles: data.vehicles.length, handled_ms: handledMs, frame_ms: performance.now() - startedMs });
        if (this.renderTimes.length > RENDER_TIMES_KEPT) this.renderTimes.shift();
      }, 0),
    );
  }

  // The first fresh mother's clock, in the configured order; none fresh, the first heard (her last clock).
  motherClockUtcS(vehicles) {
    let firstFresh = null;
    let firstHeard = null;
    for (const vehicle of vehicles) {
      const rank = this.palette.configured.indexOf(vehicle.system_id);
      if (rank < 0 || vehicle.vehicle_utc_s === null) continue;
      if (!vehicle.stale && (firstFresh === null || rank < firstFresh.rank)) firstFresh = { rank, vehicle };
      if (firstHeard === null || rank < firstHeard.rank) firstHeard = { rank, vehicle };
    }
    return (firstFresh ?? firstHeard)?.vehicle.vehicle_utc_s ?? null;
  }

  applyExecution(data) {
    if (data.plan_id === null) return;
    if (this.record === null && this.planTimer === null) this.schedulePlan(data.plan_id);
    if (!this.record || data.plan_id !== this.record.id) return;
    const startedMs = performance.now();
    this.table.showExecution(data);
    this.executionTimes.push({ uavs: data.uavs.length, handled_ms: performance.now() - startedMs });
    if (this.executionTimes.length > RENDER_TIMES_KEPT) this.executionTimes.shift();
  }

  // ------------------------------------------------------------ plans

  // A plan announced on the stream: the list is read again and the plan shown (unless one was chosen), once the
  // announcements settle (a connection replays them all).
  schedulePlan(planId) {
    clearTimeout(this.planTimer);
    this.planTimer = setTimeout(() => {
      this.planTimer = null;
      this.refreshPlanList(false);
      if (!this.pinned && planId !== this.record?.id) this.loadPlan(planId, false);
    }, PLAN_SETTLE_MS);
  }

  async loadPlan(planId, pinned) {
    try {
      this.showPlan(await this.api.json("GET", `plans/${planId}`), pinned);
    } catch (error) {
      this.message(`plan ${planId}: ${error.message}`, "error");
    }
  }

  showPlan(record, pinned) {
    this.record = record;
    this.pinned = pinned;
    const plan = record.plan;
    this.planColours = this.palette.planColours(plan);
    this.map.showPlan(plan, this.planColours);
    this.map.colourUavs(uavColours(plan, this.planColours));
    this.timeline.show(plan, this.planColours);
    this.table.show(plan, this.planColours);
    this.drawRoutes();
    const solver = plan.solver;
    $("plan-summary").textContent =
      `${record.id}${record.replaces ? ` (replaces ${record.replaces})` : ""}: ${plan.recovered}/${plan.uav_count} recovered, ` +
      `J = ${plan.objective.toFixed(4)}, completion ${plan.completion_time_s.toFixed(0)} s, ${solver.method} ${solver.status}`;
    $("plan-summary").dataset.planId = record.id;
    const select = $("plan-select");
    if (![...select.options].some((o) => o.value === record.id)) select.add(new Option(record.id, record.id), 0);
    select.value = record.id;
    const missionUav = $("mission-uav");
    missionUav.replaceChildren(...plan.uavs.filter((u) => u.recovered).map((u) => new Option(`UAV ${u.id}`, u.id)));
    for (const button of document.querySelectorAll("[data-plot], #mission-view, #mission-download")) button.disabled = false;
    this.updateButtons();
    this.map.fitOnce();
    if (this.uploadedPlans.has(record.id)) this.showUploadOf(record.id);
  }

  showUploadOf(planId) {
    this.api.json("GET", `plans/${planId}/upload`).then(
      (upload) => {
        if (this.record?.id === planId) this.table.showUpload(upload);
      },
      (error) => this.message(`upload of ${planId}: ${error.message}`, "error"),
    );
  }

  async refreshPlanList(showNewest) {
    try {
      const summaries = await this.api.json("GET", "plans");
      const select = $("plan-select");
      const current = this.record?.id ?? "";
      select.replaceChildren(
        ...summaries.reverse().map((s) => new Option(`${s.id} · ${s.name || s.source} · ${s.recovered}/${s.uav_count}`, s.id)),
      );
      select.value = current;
      if (showNewest && summaries.length && this.record === null) this.loadPlan(summaries[0].id, false);
    } catch (error) {
      if (error.status !== 401) this.message(`plans: ${error.message}`, "error");
    }
  }

  // Each configured mother's route from her autopilot (one mother: GET /mother/route, as always).
  async loadRoute() {
    if (!this.config.mavlink) return; // explicit-scenario plans only: the shown plan's routes are the ones
    const paths = this.palette.several ? this.palette.configured.map((id) => `mothers/${id}/route`) : ["mother/route"];
    const answers = await Promise.allSettled(paths.map((path) => this.api.json("GET", path)));
    // A mother who does not answer (no link, no mission): the shown plan's route stands in for hers.
    this.liveRoutes = new Map(
      answers.filter((a) => a.status === "fulfilled").map(({ value }) => [value.system_id, { route: value.route, origin: value.origin }]),
    );
    this.drawRoutes();
  }

  // The routes read from the mothers, and the shown plan's for any mother not read.
  drawRoutes() {
    const routes = [];
    for (const [systemId, { route, origin }] of this.liveRoutes) routes.push({ systemId, route, origin, colour: this.routeColour(systemId) });
    if (this.record) {
      const plan = this.record.plan;
      for (const { systemId, route } of planRoutes(plan, this.config.mother_system_id)) {
        if (!this.liveRoutes.has(systemId)) routes.push({ systemId, route, origin: plan.origin, colour: this.routeColour(systemId) });
      }
    }
    this.map.showRoutes(routes);
  }

  // Null: the one mother's red.
  routeColour(systemId) {
    return this.planColours.get(systemId) ?? (this.palette.several ? this.palette.configuredColour(systemId) : null);
  }

  // ------------------------------------------------------------ actions

  async act(what, action) {
    if (this.busy) return;
    this.busy = true;
    this.updateButtons();
    this.message(`${what}…`);
    try {
      await action();
    } catch (error) {
      this.message(`${what} failed: ${error.message}`, "error");
    } finally {
      this.busy = false;
      this.updateButtons();
    }
  }

  updateButtons() {
    const hasPlan = this.record !== null;
    $("plan-button").disabled = this.busy;
    for (const id of ["upload-button", "start-button", "replan-button"]) $(id).disabled = this.busy || !hasPlan;
  }

  async makePlan(replaces) {
    const leadTimeS = Number($("lead-time").value);
    const body = { source: "live", name: replaces ? "console replan" : "console", lead_time_s: leadTimeS };
    if (replaces) Object.assign(body, { replaces, reason: "replanned from the console" });
    const record = await this.api.json("POST", "plans", body);
    this.showPlan(record, false);
    this.message(`plan ${record.id}: ${record.plan.recovered}/${record.plan.uav_count} recovered`);
  }

  async upload(start) {
    const planId = this.record.id;
    const upload = await this.api.json("POST", `plans/${planId}/upload`, { start, allow_late: $("allow-late").checked });
    if (this.record?.id === planId) this.table.showUpload(upload);
    const ok = upload.vehicles.filter((v) => v.ok).length;
    this.message(`upload ${upload.state}: ${ok}/${upload.vehicles.length} verified${start ? " and started" : ""}`, upload.state === "done" ? "" : "error");
  }

  async viewPlot(name) {
    const planId = this.record.id;
    try {
      const { blob } = await this.api.blob(`plans/${planId}/plot/${name}.png`);
      const image = document.createElement("img");
      image.alt = `${name} plot of plan ${planId}`;
      this.openViewer(`${name} — plan ${planId}`, blob, `plan-${planId}-${name}.png`, image);
      image.src = $("viewer-download").href;
    } catch (error) {
      this.message(`plot ${name}: ${error.message}`, "error");
    }
  }

  async viewMission(download) {
    const planId = this.record.id;
    const uavId = $("mission-uav").value;
    const format = $("mission-format").value;
    try {
      const { blob, filename } = await this.api.blob(`plans/${planId}/missions/${uavId}?format=${format}`);
      const pre = document.createElement("pre");
      pre.textContent = await blob.text();
      this.openViewer(`UAV ${uavId} mission (${format}) — plan ${planId}`, blob, filename ?? `plan-${planId}-uav-${uavId}.${format}`, pre);
      if (download) $("viewer-download").click();
    } catch (error) {
      this.message(`mission of UAV ${uavId}: ${error.message}`, "error");
    }
  }

  openViewer(title, blob, filename, content) {
    const link = $("viewer-download");
    if (link.href) URL.revokeObjectURL(link.href);
    link.href = URL.createObjectURL(blob);
    link.download = filename;
    $("viewer-title").textContent = title;
    $("viewer-body").replaceChildren(content);
    $("viewer").showModal();
  }

  message(text, kind = "") {
    const element = $("action-message");
    element.textContent = text;
    element.dataset.kind = kind;
  }

  hooks() {
    return {
      applyTelemetry: (data) => this.applyTelemetry(data),
      renderTimes: () => this.renderTimes.slice(),
      executionTimes: () => this.executionTimes.slice(),
      clearRenderTimes: () => {
        this.renderTimes = [];
        this.executionTimes = [];
      },
      telemetryCount: () => this.telemetryCount,
      shownPlanId: () => this.record?.id ?? null,
      vehiclePositions: () => this.map.positions(),
    };
  }
}

async function boot() {
  const response = await fetch("console/config.json", { cache: "no-store" });
  const app = new ConsoleApp(await response.json());
  window.recoveryConsole = app.hooks();
  app.start();
}

boot().catch((error) => {
  $("action-message").textContent = `the console could not start: ${error.message}`;
  console.error(error);
});

// The mothers' routes of a plan: one `mother` (hers is the configured mother's when it names none), or several
// `mothers` (issue 13).
function planRoutes(plan, motherSystemId) {
  if (plan.mothers) return plan.mothers.map((mother) => ({ systemId: mother.system_id, route: mother.route }));
  return [{ systemId: plan.mother.system_id ?? motherSystemId, route: plan.mother.route }];
}

// A plan for several mothers: each UAV's system id -> its mother's colour, slate for one nobody recovers (blue
// would read as the first mother's). Empty for a plan for one mother.
function uavColours(plan, planColours) {
  const colours = new Map();
  if (!plan.mothers) return colours;
  for (const uav of plan.uavs) colours.set(uav.system_id ?? uav.id, planColours.get(uav.mother_system_id) ?? UNRECOVERED_UAV_COLOUR);
  return colours;
}
