// The timeline: one row per UAV of the shown plan (in recovery order, then the others), its recovery
// windows as bars, its planned recovery as a numbered mark, and a "now" cursor (the mothers' clock against
// the plan's epoch), all in seconds from the epoch. Plain SVG.
// A plan for several mothers has a lane group per mother (as the plots' timeline has a panel per mother): a
// heading row in her colour (data-timeline-mother), then her UAVs in her recovery order, their windows (those on
// her route) and marks in her colour; then the UAVs nobody recovers. The marks keep the plan's overall order.

const SVG = "http://www.w3.org/2000/svg";
const ROW_PX = 16;
const LEFT_PX = 58;
const TOP_PX = 18;

function svgElement(name, attributes, parent) {
  const element = document.createElementNS(SVG, name);
  for (const [key, value] of Object.entries(attributes)) element.setAttribute(key, String(value));
  if (parent) parent.appendChild(element);
  return element;
}

function tickStep(spanS) {
  for (const step of [10, 30, 60, 120, 300, 600, 1200, 1800, 3600]) if (spanS / step <= 10) return step;
  return 7200;
}

export class Timeline {
  constructor(element) {
    this.element = element;
    this.svg = null;
    this.cursor = null;
    this.endS = 1;
    this.widthPx = 0;
  }

  // `colours`: MotherPalette.planColours(plan), empty for a plan for one mother.
  show(plan, colours) {
    this.element.replaceChildren();
    this.svg = null;
    this.cursor = null;
    if (!plan) return;
    const orderOf = new Map(plan.sequence.map((uavId, index) => [uavId, index + 1]));
    const rows = plan.mothers
      ? laneGroups(plan, orderOf, colours)
      : [...plan.uavs].sort((a, b) => (orderOf.get(a.id) ?? 1e9) - (orderOf.get(b.id) ?? 1e9) || a.id - b.id).map((uav) => ({ uav }));
    let endS = plan.completion_time_s;
    for (const { uav } of rows) for (const [, to] of uav?.windows_s ?? []) endS = Math.max(endS, to);
    this.endS = Math.max(endS * 1.03, 1);
    this.widthPx = Math.max(this.element.clientWidth - 4, 400);
    const heightPx = TOP_PX + rows.length * ROW_PX + 4;
    const svg = svgElement("svg", { width: this.widthPx, height: heightPx, "data-timeline": "" }, this.element);
    const step = tickStep(this.endS);
    for (let t = 0; t <= this.endS; t += step) {
      const x = this.x(t);
      svgElement("line", { x1: x, x2: x, y1: TOP_PX - 4, y2: heightPx, class: "grid" }, svg);
      svgElement("text", { x: x + 2, y: 11 }, svg).textContent = `${t} s`;
    }
    rows.forEach(({ uav, heading, colour }, index) => {
      const y = TOP_PX + index * ROW_PX;
      if (heading !== undefined) {
        const group = svgElement("g", { "data-timeline-mother": heading.systemId ?? "" }, svg);
        if (colour) svgElement("rect", { x: 0, y: y + 2, width: this.widthPx, height: ROW_PX - 3, style: `fill: ${colour}`, class: "lane" }, group);
        svgElement("text", { x: 2, y: y + 11, class: "lane-title" }, group).textContent = heading.text;
        return;
      }
      svgElement("text", { x: 2, y: y + 11 }, svg).textContent = `UAV ${uav.id}`;
      const fill = colour ? { style: `fill: ${colour}` } : {}; // a style: the classes' fill would win over an attribute
      for (const [from, to] of uav.windows_s) {
        const width = Math.max(this.x(to) - this.x(from), 1);
        svgElement("rect", { x: this.x(from), y: y + 3, width, height: ROW_PX - 6, rx: 2, class: "window", ...fill }, svg);
      }
      const order = orderOf.get(uav.id);
      if (order !== undefined && uav.recovery_time_s !== null) {
        const x = this.x(uav.recovery_time_s);
        const mark = svgElement("g", { "data-timeline-order": order }, svg);
        svgElement("circle", { cx: x, cy: y + ROW_PX / 2, r: 6.5, class: "recovery", ...fill }, mark);
        const label = svgElement("text", { x, y: y + ROW_PX / 2 + 3.5, "text-anchor": "middle", class: "order" }, mark);
        label.textContent = order;
      }
    });
    this.cursor = svgElement("line", { x1: -10, x2: -10, y1: TOP_PX - 6, y2: heightPx, class: "now" }, svg);
    svgElement("title", {}, this.cursor).textContent = "now";
    this.svg = svg;
  }

  x(timeS) {
    return LEFT_PX + (Math.max(timeS, 0) / this.endS) * (this.widthPx - LEFT_PX - 6);
  }

  setNow(nowS) {
    if (this.cursor === null) return;
    const x = nowS === null ? -10 : this.x(Math.min(nowS, this.endS));
    this.cursor.setAttribute("x1", x);
    this.cursor.setAttribute("x2", x);
    this.cursor.dataset.nowS = nowS === null ? "" : nowS.toFixed(1);
  }
}

// A plan for several mothers, row by row: each mother's heading and then her UAVs in her order; then the others.
function laneGroups(plan, orderOf, colours) {
  const byId = new Map(plan.uavs.map((uav) => [uav.id, uav]));
  const rows = [];
  for (const mother of plan.mothers) {
    const colour = colours.get(mother.system_id);
    const text = `mother ${mother.system_id}: ${mother.recovered} recovered, completion ${mother.completion_time_s.toFixed(0)} s`;
    rows.push({ heading: { systemId: mother.system_id, text }, colour });
    for (const uavId of mother.sequence) rows.push({ uav: byId.get(uavId), colour });
  }
  const others = plan.uavs.filter((uav) => !orderOf.has(uav.id));
  if (others.length) {
    rows.push({ heading: { systemId: null, text: `not recovered: ${others.length}` }, colour: null });
    for (const uav of others.sort((a, b) => a.id - b.id)) rows.push({ uav, colour: null });
  }
  return rows;
}
