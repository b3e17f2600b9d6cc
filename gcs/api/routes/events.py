"""GET /events: the service's events as a Server-Sent Events stream (text/event-stream).

Each event is `id: N`, `event: KIND` and `data: {"id", "kind", "utc_s", "data"}` (gcs.services.events). A client
that reconnects sends Last-Event-ID (or `after`) and gets what it missed from the store. `follow=false` answers
with the events stored so far and ends, for scripts and tests.
"""

from __future__ import annotations

import json
from collections.abc import AsyncIterator
from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Header, Query
from fastapi.responses import StreamingResponse

from gcs.deps import ServicesDep
from gcs.services.events import EventLog, ServiceEvent

router = APIRouter(tags=["events"])

# A comment line this often keeps proxies from closing an idle stream, and lets the server notice a client gone.
KEEP_ALIVE_S = 15.0


def _frame(event: ServiceEvent) -> str:
    return f"id: {event.id}\nevent: {event.kind}\ndata: {json.dumps(event.to_json())}\n\n"


async def _stream(events: EventLog, after_id: int, follow: bool) -> AsyncIterator[str]:
    last = after_id
    while True:
        batch = events.after(last)
        for event in batch:
            last = event.id
            yield _frame(event)
        if batch:
            continue
        if not follow:
            return
        await anyio.to_thread.run_sync(events.wait, last, KEEP_ALIVE_S, abandon_on_cancel=True)
        if events.last_id <= last:
            yield ": keep-alive\n\n"


@router.get(
    "/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "the event stream"}},
)
async def stream_events(
    services: ServicesDep,
    after: Annotated[int, Query(ge=0, description="stream the events with an id above this")] = 0,
    follow: Annotated[
        bool, Query(description="keep the stream open for new events (false: end after the stored ones)")
    ] = True,
    last_event_id: Annotated[int | None, Header(ge=0)] = None,
) -> StreamingResponse:
    """Vehicle seen or lost, deviation, capture, miss, mother route change, plan, replan and upload events."""
    start = max(after, last_event_id or 0)
    return StreamingResponse(
        _stream(services.events, start, follow),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
