// Paths and routes in the service's format (a start pose and line and arc segments, gcs.schemas), sampled
// into points of the local plane in metres; and local metres to latitude and longitude for a basemap.
// Headings are compass degrees (0 = north, clockwise); the sampling works counter-clockwise from east.

const ARC_STEP_RAD = Math.PI / 90; // 2 degrees: under 0.2 m off a 2 km turn
const EARTH_RADIUS_M = 6371008.8;

export function compassToMathRad(headingDeg) {
  return ((90 - headingDeg) * Math.PI) / 180;
}

// Points [east_m, north_m] along start + segments, ending exactly at the path's end.
export function samplePath(start, segments) {
  let east = start.east_m;
  let north = start.north_m;
  let theta = compassToMathRad(start.heading_deg);
  const points = [[east, north]];
  for (const segment of segments) {
    if (segment.kind === "line") {
      east += segment.length_m * Math.cos(theta);
      north += segment.length_m * Math.sin(theta);
      points.push([east, north]);
      continue;
    }
    const radius = segment.radius_m;
    const sign = segment.turn === "left" ? 1 : -1; // left: counter-clockwise
    const centreEast = east - sign * radius * Math.sin(theta);
    const centreNorth = north + sign * radius * Math.cos(theta);
    const sweep = segment.length_m / radius;
    const steps = Math.max(1, Math.ceil(sweep / ARC_STEP_RAD));
    for (let step = 1; step <= steps; step += 1) {
      const at = theta + (sign * sweep * step) / steps;
      points.push([centreEast + sign * radius * Math.sin(at), centreNorth - sign * radius * Math.cos(at)]);
    }
    theta += sign * sweep;
    [east, north] = points[points.length - 1];
  }
  return points;
}

// The local plane's metres as latitude and longitude near the origin, for drawing on a basemap only: an
// equirectangular approximation of the service's azimuthal equidistant plane, off by about 30 m at 100 km
// from the origin (planning and telemetry use the exact projection on the service side).
export function localToLatLon(origin, east, north) {
  const lat0 = (origin.lat_deg * Math.PI) / 180;
  const lat = origin.lat_deg + ((north / EARTH_RADIUS_M) * 180) / Math.PI;
  const lon = origin.lon_deg + ((east / (EARTH_RADIUS_M * Math.cos(lat0))) * 180) / Math.PI;
  return [lat, lon];
}
