"""The colours a plan for several mothers is drawn in, read off the page's SVG and off the plots' figure (the
peer: gcs.plots.paths_figure, whose artists are named "path 7", "recovery 7", "route 250")."""

from __future__ import annotations

from typing import Any

from matplotlib.colors import to_hex
from playwright.sync_api import Page

from gcs.plots import paths_figure
from gcs.schemas import PlanModel


def plotted_colours(plan: dict[str, Any]) -> dict[str, str]:
    """Each artist of the plots' paths figure that names what it draws: its gid -> its colour (#rrggbb)."""
    figure = paths_figure(PlanModel.model_validate(plan))
    return {str(line.get_gid()): to_hex(line.get_color()) for line in figure.axes[0].get_lines() if line.get_gid()}


def drawn_colours(page: Page) -> dict[str, str]:
    """What the page draws, named as the plots name it: each planned path's, recovery point's and route's colour."""
    return page.evaluate(
        """() => {
            const hex = (rgb) => '#' + rgb.match(/\\d+/g).slice(0, 3)
                .map((c) => Number(c).toString(16).padStart(2, '0')).join('');
            const found = {};
            for (const path of document.querySelectorAll('[data-plan-uav-id]')) {
                found[`path ${path.dataset.planUavId}`] = path.getAttribute('stroke');
            }
            for (const route of document.querySelectorAll('[data-mother-route]')) {
                found[`route ${route.dataset.motherRoute}`] = route.getAttribute('stroke');
            }
            for (const point of document.querySelectorAll('[data-recovery-uav-id]')) {
                const border = getComputedStyle(point.firstElementChild).borderTopColor;
                found[`recovery ${point.dataset.recoveryUavId}`] = hex(border);
            }
            return found;
        }"""
    )


def expected_colours(plan: dict[str, Any], palette: list[str], configured: list[int]) -> dict[str, str]:
    """The colour the console is to give each recovered UAV's path and recovery point, and each route: its mother's,
    the palette's at her place among the configured mothers, or after them in the plan's order."""
    spare = iter(range(len(configured), len(palette)))
    colour_of = {
        mother["system_id"]: palette[
            configured.index(mother["system_id"]) if mother["system_id"] in configured else next(spare)
        ]
        for mother in plan["mothers"]
    }
    expected = {f"route {sid}": colour for sid, colour in colour_of.items()}
    for uav in plan["uavs"]:
        if uav["recovered"]:
            expected[f"path {uav['id']}"] = expected[f"recovery {uav['id']}"] = colour_of[uav["mother_system_id"]]
    return expected
