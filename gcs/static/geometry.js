// Paths and routes in the service's format (a start pose and line and arc segments, gcs.schemas), sampled
// into points of the local plane in metres; and local metres to latitude and longitude for a basemap.
// Headings are compass degrees (0 = north, clockwise); the sampling works counter-clockwise from east.

const ARC_STEP_RAD = Math.PI / 90; // 2 degrees: under 0.2 m off a 2 km turn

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

// The local plane's metres as latitude and longitude, for drawing on a basemap only. The service's plane is the
// azimuthal equidistant projection on WGS-84 (links.geodesy); this is its spherical form on the Gaussian radius at
// the origin, the metres first scaled by the meridian and prime-vertical radii there. Against the service's own
// projection: within 0.1 m at 10 km, 8 m at 100 km and 32 m at 200 km from the origin (tests/browser).
const WGS84_A_M = 6378137.0;
const WGS84_E2 = (1 / 298.257223563) * (2 - 1 / 298.257223563);

export function localToLatLon(origin, east, north) {
  const lat0 = (origin.lat_deg * Math.PI) / 180;
  const sin0 = Math.sin(lat0);
  const w = 1 - WGS84_E2 * sin0 * sin0;
  const meridianM = (WGS84_A_M * (1 - WGS84_E2)) / w ** 1.5;
  const primeVerticalM = WGS84_A_M / Math.sqrt(w);
  const gaussianM = Math.sqrt(meridianM * primeVerticalM);
  const x = (east * gaussianM) / primeVerticalM;
  const y = (north * gaussianM) / meridianM;
  const angle = Math.hypot(x, y) / gaussianM; // the central angle on the sphere
  if (angle === 0) return [origin.lat_deg, origin.lon_deg];
  const azimuth = Math.atan2(x, y);
  const lat = Math.asin(sin0 * Math.cos(angle) + Math.cos(lat0) * Math.sin(angle) * Math.cos(azimuth));
  const dLon = Math.atan2(Math.sin(azimuth) * Math.sin(angle) * Math.cos(lat0), Math.cos(angle) - sin0 * Math.sin(lat));
  return [(lat * 180) / Math.PI, origin.lon_deg + (dLon * 180) / Math.PI];
}
