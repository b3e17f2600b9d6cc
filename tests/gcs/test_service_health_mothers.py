"""/health with several mothers (RECOVERY_MOTHER_SYSTEM_IDS): each mother's state is listed, a stale mother is
named but not degrading while another is fresh (live plans go across the fresh ones), and the service is degraded
when none is. Vehicles are a raw MAVLink peer on loopback, as in test_service_metrics.py."""

from __future__ import annotations

import pytest

from tests.gcs.service_helpers import client_for, free_udp_port, settings_for
from tests.gcs.test_service_metrics import _feed, _health_if, _Peer


def _mothers(health: dict) -> dict[int, tuple[bool, bool]]:
    return {mother["system_id"]: (mother["heard"], mother["stale"]) for mother in health["mothers"]}


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_health_names_each_mother_and_degrades_only_when_none_is_fresh(tmp_path):
    port = free_udp_port()
    settings = settings_for(
        tmp_path, mavlink_urls=f"udpin:127.0.0.1:{port}", stale_after_s=0.5, mother_system_ids="250,251"
    )
    peer = _Peer(port)
    try:
        with client_for(settings) as client:
            nobody = client.get("/health").json()
            assert _mothers(nobody) == {250: (False, True), 251: (False, True)}

            # A UAV and the first mother only: the second is unheard, and a live plan can still use the first.
            first_only = _feed(
                peer, [1, 250], "UAV 1 and mother 250 fresh", lambda: _health_if(client, fresh_vehicles=2)
            )
            assert first_only["status"] == "ok" and first_only["reason"] is None
            assert _mothers(first_only) == {250: (True, False), 251: (False, True)}

            # Both mothers heard, then the first goes quiet: she is stale, the second fresh, still ok.
            _feed(peer, [1, 250, 251], "both mothers fresh", lambda: _health_if(client, fresh_vehicles=3))
            second_only = _feed(peer, [1, 251], "mother 250 stale", lambda: _health_if(client, stale_system_ids=[250]))
            assert second_only["status"] == "ok" and second_only["reason"] is None
            assert _mothers(second_only) == {250: (True, True), 251: (True, False)}

            # Only the UAV speaks: no mother is fresh, and each is named with her state.
            none_fresh = _feed(peer, [1], "both mothers stale", lambda: _health_if(client, stale_system_ids=[250, 251]))
            assert none_fresh["status"] == "degraded"
            assert "no mother is fresh (RECOVERY_MOTHER_SYSTEM_IDS: 250 stale, 251 stale" in none_fresh["reason"]
            assert _mothers(none_fresh) == {250: (True, True), 251: (True, True)}
    finally:
        peer.close()


@pytest.mark.sitl
@pytest.mark.timeout(60)
def test_one_mother_health_lists_her_and_keeps_its_messages(tmp_path):
    port = free_udp_port()
    settings = settings_for(tmp_path, mavlink_urls=f"udpin:127.0.0.1:{port}", stale_after_s=0.5, mother_system_id=250)
    peer = _Peer(port)
    try:
        with client_for(settings) as client:
            unheard = _feed(peer, [1], "UAV 1 fresh", lambda: _health_if(client, fresh_vehicles=1))
            assert unheard["status"] == "degraded"
            assert "the mother (system 250, RECOVERY_MOTHER_SYSTEM_ID) has not been heard" in unheard["reason"]
            assert _mothers(unheard) == {250: (False, True)}
    finally:
        peer.close()
