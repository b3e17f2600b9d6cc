// The map: every vehicle with its heading and trail (the mothers distinguished, stale ones grey), the
// mothers' routes, and the shown plan's paths with their recovery points numbered in recovery order. With several
// mothers each is drawn in her colour (MotherPalette), and so are her route, and the paths, recovery points and
// markers of the UAVs the shown plan gives her; with one, the mother is red and each path has a colour of its own.
// Without a tile URL it draws the local plane in metres (Leaflet's CRS.Simple: [north, east], 1 px per metre
// at zoom 0); with one, a geographic basemap, the local metres placed near the plan's origin.
// Test hooks in the DOM: data-uav-id on each vehicle marker, data-plan-uav-id on each planned path,
// data-recovery-order on each recovery point; data-mother-route (the mother's system id, when known) on each route
// and data-mother-system-id on each path of a plan for several mothers.

import { localToLatLon, samplePath } from "./geometry.js";

/* global L */

const TRAIL_POINTS = 150;
const PLAN_COLOURS = ["#00897b", "#6a1b9a", "#2e7d32", "#ad1457", "#0277bd", "#ef6c00", "#4e342e", "#283593"];
const MOTHER_COLOUR = "#d84315"; // one mother's, as var(--mother)
const UAV_COLOUR = "#1565c0"; // as var(--uav)
const STALE_COLOUR = "#9aa0a6"; // as var(--stale)
const UNRECOVERED_COLOUR = "#9aa0a6"; // the plots' grey for a UAV nobody recovers

function vehicleSvg(isMother) {
  // Drawn pointing north; rotated by the compass heading (clockwise, as CSS rotate is).
  const shape = isMother
    ? '<path class="body" d="M12 0 L21 20 L12 15 L3 20 Z"/>'
    : '<path class="body" d="M12 3 L18 19 L12 15.5 L6 19 Z"/>';
  return `<svg width="24" height="24" viewBox="0 0 24 24">${shape}</svg>`;
}

export class MapView {
  constructor(element, config, palette) {
    this.geographic = Boolean(config.tile_url);
    this.origin = config.origin;
    this.palette = palette;
    this.uavColours = new Map(); // UAV system id -> its mother's colour, in the shown plan for several mothers
    this.map = this.geographic
      ? L.map(element, { zoomControl: true, preferCanvas: false })
      : L.map(element, { crs: L.CRS.Simple, minZoom: -14, maxZoom: 3, zoomSnap: 0.25, attributionControl: false });
    if (this.geographic) {
      L.tileLayer(config.tile_url, { attribution: config.tile_attribution || "", maxZoom: 19 }).addTo(this.map);
      this.map.setView(localToLatLon(this.origin, 0, 0), 8);
    } else {
      this.map.setView([0, 0], -9);
      L.control.scale({ imperial: false, metric: true }).addTo(this.map);
    }
    this.vehicles = new Map(); // system id -> {marker, svg, trail, points, stale, label}
    this.routeLayer = L.layerGroup().addTo(this.map);
    this.planLayer = L.layerGroup().addTo(this.map);
    this.fitted = false;
  }

  // A point of a local plane: the service's (RECOVERY_ORIGIN_*, the telemetry's) unless a plan or route names its own.
  latLng(east, north, origin = this.origin) {
    return this.geographic ? localToLatLon(origin, east, north) : [north, east];
  }

  vehicleLatLng(vehicle) {
    if (this.geographic) return vehicle.lat_deg === null ? null : [vehicle.lat_deg, vehicle.lon_deg];
    if (vehicle.east_m !== null && vehicle.north_m !== null) return [vehicle.north_m, vehicle.east_m];
    return null; // no position, or too far from the origin for the local plane
  }

  updateVehicles(vehicles) {
    const seen = new Set();
    for (const vehicle of vehicles) {
      const at = this.vehicleLatLng(vehicle);
      if (at === null) continue;
      seen.add(vehicle.system_id);
      let entry = this.vehicles.get(vehicle.system_id);
      if (entry === undefined) entry = this.addVehicle(vehicle, at);
      entry.marker.setLatLng(at);
      const heading = vehicle.course_deg ?? vehicle.heading_deg ?? 0;
      entry.svg.style.transform = `rotate(${heading}deg)`;
      if (entry.stale !== vehicle.stale) {
        entry.stale = vehicle.stale;
        entry.element.classList.toggle("stale", vehicle.stale);
        entry.trail.setStyle({ color: vehicle.stale ? STALE_COLOUR : entry.colour });
      }
      entry.element.title = `${entry.name}: ${vehicle.mode}, ${vehicle.ground_speed_m_s ?? "?"} m/s, age ${vehicle.age_s.toFixed(1)} s`;
      const last = entry.points[entry.points.length - 1];
      if (last === undefined || last[0] !== at[0] || last[1] !== at[1]) {
        entry.points.push(at);
        if (entry.points.length > TRAIL_POINTS) entry.points.shift();
        entry.trail.setLatLngs(entry.points);
      }
    }
    for (const [systemId, entry] of this.vehicles) {
      if (!seen.has(systemId)) this.removeVehicle(systemId, entry);
    }
    if (this.vehicles.size) this.fitOnce();
  }

  // The first view: fitted once to what there is, then left to the operator (the fit button).
  fitOnce() {
    if (this.fitted) return;
    this.fit();
    this.fitted = true;
  }

  addVehicle(vehicle, at) {
    const isMother = this.palette.isConfigured(vehicle.system_id) || vehicle.role === "mother";
    const name = isMother ? `mother ${vehicle.system_id}` : `UAV ${vehicle.system_id}`;
    // With several mothers each is labelled with her system id: "M" alone would not say which.
    const label = isMother ? (this.palette.several ? `M${vehicle.system_id}` : "M") : vehicle.system_id;
    const icon = L.divIcon({
      className: `vehicle ${isMother ? "mother" : "uav"}`,
      html: `${vehicleSvg(isMother)}<span class="label">${label}</span>`,
      iconSize: [24, 24],
      iconAnchor: [12, 12],
    });
    // Her own colour (several mothers), or its mother's (a UAV of the shown plan for several); null: the default.
    const fill = isMother
      ? (this.palette.several ? this.palette.configuredColour(vehicle.system_id) : null)
      : (this.uavColours.get(vehicle.system_id) ?? null);
    const colour = fill ?? (isMother ? MOTHER_COLOUR : UAV_COLOUR);
    const trail = L.polyline([], { color: colour, weight: isMother ? 2.5 : 1.5, opacity: 0.55, interactive: false });
    trail.addTo(this.map);
    const marker = L.marker(at, { icon, keyboard: false, zIndexOffset: isMother ? 1000 : 0 }).addTo(this.map);
    const element = marker.getElement();
    element.dataset.uavId = String(vehicle.system_id);
    element.dataset.role = isMother ? "mother" : "uav";
    const entry = { marker, element, svg: element.querySelector("svg"), trail, points: [], stale: false, colour, name, isMother };
    if (fill !== null) element.style.setProperty("--vehicle-fill", fill);
    // A mother in her colour is outlined dark, so that she stands out from her UAVs in the same colour.
    if (isMother && fill !== null) element.classList.add("own-colour");
    this.vehicles.set(vehicle.system_id, entry);
    return entry;
  }

  // A plan for several mothers: each UAV's marker and trail in the colour given (UAV system id -> its mother's, or
  // slate when nobody recovers it); a UAV not given one, and every UAV of a plan for one mother, in the UAVs' blue.
  colourUavs(uavColours) {
    this.uavColours = uavColours;
    for (const [systemId, entry] of this.vehicles) {
      if (entry.isMother) continue;
      entry.colour = uavColours.get(systemId) ?? UAV_COLOUR;
      if (uavColours.has(systemId)) entry.element.style.setProperty("--vehicle-fill", entry.colour);
      else entry.element.style.removeProperty("--vehicle-fill");
      if (!entry.stale) entry.trail.setStyle({ color: entry.colour });
    }
  }

  removeVehicle(systemId, entry) {
    entry.marker.remove();
    entry.trail.remove();
    this.vehicles.delete(systemId);
  }

  // Each vehicle's marker position: local metres (no basemap) or latitude and longitude (basemap).
  positions() {
    const result = {};
    for (const [systemId, entry] of this.vehicles) {
      const at = entry.marker.getLatLng();
      result[systemId] = this.geographic ? { lat_deg: at.lat, lon_deg: at.lng } : { east_m: at.lng, north_m: at.lat };
    }
    return result;
  }

  // One route per mother: [{systemId, route, origin, colour}] (systemId null when the plan does not say; colour
  // null: the one mother's red).
  showRoutes(routes) {
    this.routeLayer.clearLayers();
    for (const { systemId, route, origin, colour } of routes) {
      if (!route) continue;
      const points = samplePath(route.start, route.segments).map(([e, n]) => this.latLng(e, n, origin));
      const style = { color: colour ?? MOTHER_COLOUR, weight: 2, dashArray: "8 6", opacity: 0.8, interactive: false };
      const line = L.polyline(points, style);
      line.addTo(this.routeLayer);
      line.getElement()?.setAttribute("data-mother-route", systemId === null ? "" : String(systemId));
    }
  }

  // `colours`: MotherPalette.planColours(plan), empty for a plan for one mother.
  showPlan(plan, colours) {
    this.planLayer.clearLayers();
    if (!plan) return;
    const orderOf = new Map(plan.sequence.map((uavId, index) => [uavId, index + 1]));
    for (const uav of plan.uavs) {
      if (!uav.recovered || !uav.path) continue;
      const order = orderOf.get(uav.id);
      const mother = plan.mothers ? uav.mother_system_id : null;
      const colour = plan.mothers ? colours.get(mother) ?? UNRECOVERED_COLOUR : PLAN_COLOURS[(order - 1) % PLAN_COLOURS.length];
      const by = mother === null ? "" : `, mother ${mother}`;
      const points = samplePath(uav.path.start, uav.path.segments).map(([e, n]) => this.latLng(e, n, plan.origin));
      const path = L.polyline(points, { color: colour, weight: 2, opacity: 0.9 });
      path.bindTooltip(`UAV ${uav.id}: recovery ${order}${by} at ${uav.recovery_time_s.toFixed(0)} s`, { sticky: true });
      path.addTo(this.planLayer);
      path.getElement().setAttribute("data-plan-uav-id", String(uav.id));
      if (mother !== null) path.getElement().setAttribute("data-mother-system-id", String(mother));
      const pose = uav.recovery_pose;
      const point = L.marker(this.latLng(pose.east_m, pose.north_m, plan.origin), {
        icon: L.divIcon({ className: "recovery-point", html: `<span>${order}</span>`, iconSize: [20, 20], iconAnchor: [10, 10] }),
        keyboard: false,
        zIndexOffset: 500,
      });
      point.bindTooltip(`recovery ${order}: UAV ${uav.id}${by} at ${uav.recovery_time_s.toFixed(0)} s`);
      point.addTo(this.planLayer);
      const element = point.getElement();
      element.dataset.recoveryOrder = String(order);
      element.dataset.recoveryUavId = String(uav.id);
      if (mother !== null) element.firstElementChild.style.borderColor = colour;
    }
  }

  fit() {
    const bounds = L.latLngBounds([]);
    for (const entry of this.vehicles.values()) bounds.extend(entry.marker.getLatLng());
    for (const group of [this.routeLayer, this.planLayer]) {
      group.eachLayer((layer) => {
        if (layer.getBounds) bounds.extend(layer.getBounds());
        else if (layer.getLatLng) bounds.extend(layer.getLatLng());
      });
    }
    if (bounds.isValid()) this.map.fitBounds(bounds, { padding: [30, 30], maxZoom: this.geographic ? 14 : 0 });
  }
}
