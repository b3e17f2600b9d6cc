"""GET /events: the service's events as a Server-Sent Events stream (text/event-stream).

Each stored event is `id: N`, `event: KIND` and `data: {"id", "kind", "utc_s", "data"}` (gcs.services.events). A
client that reconnects sends Last-Event-ID (or `after`) and gets what it missed from the store. `follow=false`
answers with the events stored so far and ends, for scripts and tests.

`live=true` adds the live-only events (gcs.services.live_stream) to the same stream: a `telemetry` snapshot of
every vehicle RECOVERY_STREAM_TELEMETRY_RATE_HZ times a second and an `execution` update of the active plan
RECOVERY_STREAM_EXECUTION_RATE_HZ times a second. They are never stored and carry no `id:` line, so
Last-Event-ID keeps naming the last stored event. With `follow=false` the stored events are followed by one of
each, then the stream ends.
"""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator
from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Header, Query
from fastapi.responses import StreamingResponse
from pydantic import BeforeValidator, Field

from gcs.deps import ServicesDep
from gcs.services.events import EventLog, ServiceEvent
from gcs.services.live_stream import LiveEvent, LiveFeed

router = APIRouter(tags=["events"])

# A comment line this often keeps proxies from closing an idle stream, and lets the server notice a client gone.
KEEP_ALIVE_S = 15.0


def _frame(event: ServiceEvent) -> str:
    return f"id: {event.id}\nevent: {event.kind}\ndata: {json.dumps(event.to_json())}\n\n"


def _live_frame(event: LiveEvent) -> str:
    return f"event: {event.kind}\ndata: {json.dumps(event.to_json())}\n\n"


async def _stream(events: EventLog, after_id: int, follow: bool, live: LiveFeed | None) -> AsyncIterator[str]:
    last = after_id
    next_telemetry_s = next_execution_s = time.monotonic()
    while True:
        batch = events.after(last)
        for event in batch:
            last = event.id
            yield _frame(event)
        if batch:
            continue
        if live is not None:
            now_s = time.monotonic()
            if now_s >= next_telemetry_s:
                next_telemetry_s = max(next_telemetry_s + live.telemetry_period_s, now_s)
                yield _live_frame(await anyio.to_thread.run_sync(live.telemetry))
            if now_s >= next_execution_s:
                next_execution_s = max(next_execution_s + live.execution_period_s, now_s)
                yield _live_frame(await anyio.to_thread.run_sync(live.execution))
        if not follow:
            return
        wait_s = KEEP_ALIVE_S
        if live is not None:
            wait_s = max(min(next_telemetry_s, next_execution_s) - time.monotonic(), 0.0)
        await anyio.to_thread.run_sync(events.wait, last, wait_s, abandon_on_cancel=True)
        if live is None and events.last_id <= last:
            yield ": keep-alive\n\n"


def _event_id_text(value: object) -> object:
    """An event id as a query or a header gives it: decimal digits (pydantic would take "0.0" or " 1 " too)."""
    if isinstance(value, str) and not (value.isascii() and value.isdigit()):
        raise ValueError("an event id is a whole number written in decimal digits")
    return value


EventId = Annotated[int, Field(ge=0), BeforeValidator(_event_id_text)]


@router.get(
    "/events",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}, "description": "the event stream"}},
)
async def stream_events(
    services: ServicesDep,
    after: Annotated[EventId, Query(description="stream the events with an id above this")] = 0,
    follow: Annotated[
        bool, Query(description="keep the stream open for new events (false: end after the stored ones)")
    ] = True,
    live: Annotated[
        bool,
        Query(
            description="add the live-only events, never stored and without an id: `telemetry` (every vehicle, "
            "RECOVERY_STREAM_TELEMETRY_RATE_HZ) and `execution` (the active plan, RECOVERY_STREAM_EXECUTION_RATE_HZ)"
        ),
    ] = False,
    last_event_id: Annotated[EventId | None, Header()] = None,
) -> StreamingResponse:
    """Vehicle seen or lost, deviation, capture, miss, mother route change, plan, replan and upload events; with
    `live`, telemetry snapshots and execution updates too."""
    start = max(after, last_event_id or 0)
    return StreamingResponse(
        _stream(services.events, start, follow, services.live if live else None),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
