"""The operator's console: GET / (the page), GET /console/config.json and the static files under /console/static/.

The page is plain HTML, CSS and JavaScript modules shipped in the package (gcs/static, package data in
pyproject.toml), with Leaflet vendored at a pinned version (gcs/static/vendor/): no build step, no CDN. These
routes are open without the token (gcs.api.middleware.OPEN_PREFIXES): they hold no data, and the page must load
to ask the operator for the token; everything it shows comes from the protected API. They are left out of the
OpenAPI document, which describes the API.

The page's Content-Security-Policy allows requests to the service itself only (and, with
RECOVERY_CONSOLE_TILE_URL, images from the tile server), so the browser itself refuses anything else.

The config names every configured mother (`mother_system_ids`, the first first; `mother_system_id` is the first,
for pages that know one) and sends the plots' mother colours (gcs.plots.mother_colour), so that the page draws
each mother in the colour her plots give her without a second copy of the palette.
"""

from __future__ import annotations

from importlib import resources
from urllib.parse import urlsplit

from fastapi import APIRouter, FastAPI, Request
from fastapi.responses import HTMLResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from gcs.core.config import Settings

router = APIRouter(tags=["console"], include_in_schema=False)

STATIC_PREFIX = "/console/static"
# mother_colour is matplotlib's tab10: it repeats after ten colours, the page wraps around as it does.
MOTHER_PALETTE_SIZE = 10


def _static_text(name: str) -> str:
    return (resources.files("gcs") / "static" / name).read_text(encoding="utf-8")


def _mother_colours_hex() -> list[str]:
    # matplotlib is imported here, on the first config request, not when the app is built.
    from matplotlib.colors import to_hex

    from gcs.plots import mother_colour

    return [to_hex(mother_colour(index)) for index in range(MOTHER_PALETTE_SIZE)]


def _content_security_policy(settings: Settings) -> str:
    images = "'self' data: blob:"
    if settings.console_tile_url:
        parts = urlsplit(settings.console_tile_url)
        images += f" {parts.scheme}://{parts.netloc.replace('{s}', '*')}"  # {s}: Leaflet's subdomains
    return (
        "default-src 'self'; script-src 'self'; connect-src 'self'; "
        f"img-src {images}; style-src 'self' 'unsafe-inline'; object-src 'none'; base-uri 'none'; "
        "frame-ancestors 'none'"
    )


@router.get("/", response_class=HTMLResponse)
def console_page(request: Request) -> HTMLResponse:
    settings: Settings = request.app.state.settings
    return HTMLResponse(
        _static_text("index.html"),
        headers={"Content-Security-Policy": _content_security_policy(settings), "Cache-Control": "no-cache"},
    )


@router.get("/console/config.json")
def console_config(request: Request) -> JSONResponse:
    """What the page needs before it has the token: whether the API wants one, and the map's settings."""
    settings: Settings = request.app.state.settings
    return JSONResponse(
        {
            "token_required": settings.api_token is not None,
            "mavlink": bool(settings.mavlink_url_list),
            "tile_url": settings.console_tile_url or None,
            "tile_attribution": settings.console_tile_attribution,
            "origin": {
                "lat_deg": settings.origin_lat_deg,
                "lon_deg": settings.origin_lon_deg,
                "alt_m": settings.origin_alt_m,
            },
            "mother_system_id": settings.mother_system_id,
            "mother_system_ids": list(settings.mother_system_id_list),
            "mother_colours": _mother_colours_hex(),
            "stale_after_s": settings.stale_after_s,
            "telemetry_rate_hz": settings.stream_telemetry_rate_hz,
        },
        headers={"Cache-Control": "no-cache"},
    )


def install(app: FastAPI) -> None:
    """Add the console's routes and static files to the app."""
    app.include_router(router)
    app.mount(STATIC_PREFIX, StaticFiles(packages=[("gcs", "static")]), name="console-static")
