// The execution table (each UAV of the shown plan: its recovery order, the monitor's state, its mode and its
// errors along and across track) and the event log. Rows are made once per plan and updated in place.

const LOG_LINES_KEPT = 300;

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
  constructor(body, note) {
    this.body = body;
    this.note = note;
    this.rows = new Map(); // UAV id -> {row, state, mode, along, across}
  }

  show(plan) {
    this.body.replaceChildren();
    this.rows.clear();
    this.note.textContent = "";
    if (!plan) return;
    const orderOf = new Map(plan.sequence.map((uavId, index) => [uavId, index + 1]));
    const uavs = [...plan.uavs].sort((a, b) => (orderOf.get(a.id) ?? 1e9) - (orderOf.get(b.id) ?? 1e9) || a.id - b.id);
    for (const uav of uavs) {
      const row = document.createElement("tr");
      row.dataset.executionUavId = String(uav.id);
      cell(row).textContent = orderOf.get(uav.id) ?? "";
      cell(row).textContent = uav.id;
      const badge = document.createElement("span");
      badge.className = "badge";
      cell(row, "state").appendChild(badge);
      const entry = { row, badge, mode: cell(row), along: cell(row), across: cell(row), monitored: false };
      cell(row).textContent = fixed(uav.recovery_time_s, 0);
      this.rows.set(uav.id, entry);
      this.setState(entry, uav.recovered ? "planned" : "not recovered");
      this.body.appendChild(row);
    }
    this.note.textContent = "not started";
  }

  setState(entry, state) {
    if (entry.badge.dataset.state === state) return;
    entry.badge.dataset.state = state;
    entry.badge.textContent = state.replace("_", " ");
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
      entry.mode.textContent = uav.mode ?? "–";
      entry.along.textContent = fixed(uav.along_track_time_error_s, 1);
      entry.across.textContent = fixed(uav.cross_track_now_m, 0);
    }
    const captured = execution.uavs.filter((uav) => uav.captured).length;
    const planned = execution.uavs.filter((uav) => uav.planned_recovered).length;
    const clock = execution.vehicle_time_s === null ? "" : `, t = ${execution.vehicle_time_s.toFixed(0)} s`;
    this.note.textContent = `${captured}/${planned} captured${clock}`;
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
