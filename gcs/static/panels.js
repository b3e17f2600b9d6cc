// The execution table (each UAV of the shown plan: its recovery order, the monitor's state, its mode and its
// errors along and across track) and the event log. Rows are made once per plan and updated in place.
// A plan for several mothers adds the table's mother column (each UAV's, as the execution report gives it) and
// the mothers' own rows (each judged against her planned route: the report's `mothers`).

const LOG_LINES_KEPT = 300;

// What each state means, for the badge's tooltip.
const STATE_HELP = {
  planned: "in the plan, not uploaded yet",
  "not recovered": "the plan cannot recover it",
  uploaded: "its mission is on board, not started",
  started: "its mission is started",
  "upload failed": "its upload failed",
  awaiting_epoch: "before the plan's epoch: on its way to its first item, judged on its link and capture only",
  on_track: "on its planned path and schedule",
  deviating: "beyond the deviating thresholds",
  off_plan: "not in AUTO, or beyond the off-plan thresholds",
  lost: "its telemetry is stale",
  captured: "captured by its mother",
  missed: "not captured after its planned time",
  on_route: "on her planned route and schedule",
  off_route: "off her planned route or schedule: the meeting points no longer hold",
  not_judged: "not judged yet: before the plan's epoch, or no recent telemetry",
};

function swatch(colour) {
  const element = document.createElement("span");
  element.className = "swatch";
  if (colour) element.style.background = colour;
  return element;
}

function cell(row, className = "") {
  const td = document.createElement("td");
  if (className) td.className = className;
  row.appendChild(td);
  return td;
}

function fixed(value, digits) {
  if (value === null || value === undefined) return "–";
  const text = value.toFixed(digits);
  return Number(text) === 0 ? (0).toFixed(digits) : text; // no "-0"
}

export class ExecutionTable {
  // `elements`: the UAVs' tbody, the note, the mother column's heading, and the mothers' table and its tbody.
  constructor({ body, note, motherHeading, mothersTable, mothersBody }) {
    this.body = body;
    this.note = note;
    this.motherHeading = motherHeading;
    this.mothersTable = mothersTable;
    this.mothersBody = mothersBody;
    this.rows = new Map(); // UAV id -> {row, badge, mother, mode, along, across, monitored}
    this.motherRows = new Map(); // mother system id -> {row, badge, along, across, captured}
    this.colours = new Map();
  }

  // `colours`: MotherPalette.planColours(plan), empty for a plan for one mother.
  show(plan, colours) {
    this.body.replaceChildren();
    this.mothersBody.replaceChildren();
    this.rows.clear();
    this.motherRows.clear();
    this.colours = colours;
    this.note.textContent = "";
    const several = Boolean(plan?.mothers);
    this.motherHeading.hidden = !several;
    this.mothersTable.hidden = !several;
    this.body.closest("table").classList.toggle("several", several); // one column more: tighter cells
    if (!plan) return;
    const orderOf = new Map(plan.sequence.map((uavId, index) => [uavId, index + 1]));
    const uavs = [...plan.uavs].sort((a, b) => (orderOf.get(a.id) ?? 1e9) - (orderOf.get(b.id) ?? 1e9) || a.id - b.id);
    for (const uav of uavs) {
      const row = document.createElement("tr");
      row.dataset.executionUavId = String(uav.id);
      cell(row).textContent = orderOf.get(uav.id) ?? "";
      cell(row).textContent = uav.id;
      const mother = several ? cell(row, "mother") : null;
      const badge = document.createElement("span");
      badge.className = "badge";
      cell(row, "state").appendChild(badge);
      const entry = { row, badge, mother, mode: cell(row, "mode"), along: cell(row, "along"), across: cell(row, "across"), monitored: false };
      cell(row, "recovery").textContent = fixed(uav.recovery_time_s, 0);
      this.rows.set(uav.id, entry);
      if (mother) this.setMother(entry, uav.mother_system_id ?? null);
      this.setState(entry, uav.recovered ? "planned" : "not recovered");
      this.body.appendChild(row);
    }
    for (const mother of plan.mothers ?? []) this.addMotherRow(mother);
    this.note.textContent = "not started";
  }

  addMotherRow(mother) {
    const row = document.createElement("tr");
    row.dataset.executionMotherId = String(mother.system_id);
    const name = cell(row, "mother");
    name.append(swatch(this.colours.get(mother.system_id)), `mother ${mother.system_id}`);
    const badge = document.createElement("span");
    badge.className = "badge";
    cell(row, "state").appendChild(badge);
    const entry = { row, badge, along: cell(row, "along"), across: cell(row, "across"), captured: cell(row, "captured") };
    entry.captured.textContent = `0/${mother.recovered}`;
    this.motherRows.set(mother.system_id, entry);
    this.setState(entry, "not_judged");
    this.mothersBody.appendChild(row);
  }

  setMother(entry, systemId) {
    if (entry.mother.dataset.motherSystemId === String(systemId ?? "")) return;
    entry.mother.dataset.motherSystemId = String(systemId ?? "");
    entry.mother.replaceChildren(...(systemId === null ? ["–"] : [swatch(this.colours.get(systemId)), String(systemId)]));
  }

  setState(entry, state) {
    if (entry.badge.dataset.state === state) return;
    entry.badge.dataset.state = state;
    entry.badge.textContent = state.replaceAll("_", " ");
    entry.badge.title = STATE_HELP[state] ?? "";
    entry.row.dataset.state = state;
  }

  // The answer of POST /plans/{id}/upload: each vehicle's result.
  showUpload(upload) {
    for (const vehicle of upload.vehicles) {
      const entry = this.rows.get(vehicle.uav_id);
      if (entry === undefined || entry.monitored) continue; // the execution monitor's state is newer news
      this.setState(entry, vehicle.ok ? (upload.start && vehicle.started ? "started" : "uploaded") : "upload failed");
      entry.row.title = vehicle.reason || "";
    }
    this.note.textContent = `upload ${upload.state}${upload.start ? ", started" : ""}`;
  }

  // A live `execution` event (gcs.services.live_stream).
  showExecution(execution) {
    for (const uav of execution.uavs) {
      const entry = this.rows.get(uav.id);
      if (entry === undefined) continue;
      if (uav.state) {
        this.setState(entry, uav.state);
        entry.monitored = true;
      }
      if (entry.mother) this.setMother(entry, uav.mother_system_id ?? null);
      entry.mode.textContent = uav.mode ?? "–";
      entry.along.textContent = fixed(uav.along_track_time_error_s, 1);
      entry.across.textContent = fixed(uav.cross_track_now_m, 0);
    }
    if (this.motherRows.size) this.showMothers(execution);
    const captured = execution.uavs.filter((uav) => uav.captured).length;
    const planned = execution.uavs.filter((uav) => uav.planned_recovered).length;
    const clock = execution.vehicle_time_s === null ? "" : `, t = ${execution.vehicle_time_s.toFixed(0)} s`;
    this.note.textContent = `${captured}/${planned} captured${clock}`;
  }

  // Each mother against her planned route; one the report leaves out is not judged yet.
  showMothers(execution) {
    const judged = new Map((execution.mothers ?? []).map((mother) => [mother.system_id, mother]));
    for (const [systemId, entry] of this.motherRows) {
      const mother = judged.get(systemId);
      this.setState(entry, mother === undefined ? "not_judged" : mother.on_route ? "on_route" : "off_route");
      entry.along.textContent = fixed(mother?.along_track_time_error_s, 1);
      entry.across.textContent = fixed(mother?.cross_track_now_m, 0);
      const hers = execution.uavs.filter((uav) => uav.mother_system_id === systemId && uav.planned_recovered);
      entry.captured.textContent = `${hers.filter((uav) => uav.captured).length}/${hers.length}`;
    }
  }
}

function describe(kind, data) {
  switch (kind) {
    case "vehicle_seen":
      return `${data.role ?? "vehicle"} ${data.system_id} seen${data.mode ? `, ${data.mode}` : ""}`;
    case "vehicle_lost":
      return `vehicle ${data.system_id} lost${data.expired ? " (expired)" : ""}`;
    case "plan":
    case "replan":
      return `plan ${data.plan_id}: ${data.recovered}/${data.uav_count} recovered${data.replaces ? `, replaces ${data.replaces}` : ""}${data.reason ? ` (${data.reason})` : ""}${data.outcome ? ` ${data.outcome}` : ""}`;
    case "upload":
      return `plan ${data.plan_id}: ${data.state}${data.start ? ", started" : ""}, ${data.uploaded_uavs?.length ?? 0} uploaded${data.failed_uavs?.length ? `, failed ${data.failed_uavs.join(" ")}` : ""}`;
    case "capture":
    case "miss":
    case "deviation":
      return `UAV ${data.uav_id} ${data.previous ?? "–"} → ${data.state}${data.mode ? ` (${data.mode})` : ""}`;
    case "mother_route_change":
      if (data.cause === "off_route") {
        return `mother ${data.system_id}: off the planned route, ${fixed(data.cross_track_now_m, 0)} m across, ${fixed(data.along_track_time_error_s, 1)} s along`;
      }
      return `mother ${data.system_id}: ${data.items_before} → ${data.items_now} mission items`;
    default:
      return JSON.stringify(data);
  }
}

export class EventLogView {
  constructor(list) {
    this.list = list;
  }

  add(envelope) {
    const item = document.createElement("li");
    item.dataset.kind = envelope.kind;
    if (envelope.id !== null) item.dataset.eventId = String(envelope.id);
    const time = new Date(envelope.utc_s * 1000).toLocaleTimeString([], { hour12: false });
    const kind = document.createElement("span");
    kind.className = "kind";
    kind.textContent = envelope.kind;
    item.append(`${time} `, kind, describe(envelope.kind, envelope.data || {}));
    this.list.prepend(item);
    while (this.list.childElementCount > LOG_LINES_KEPT) this.list.lastElementChild.remove();
  }
}
