"""MAVSDK's MissionRawServer (the mavsdk 4.x native binding) as a vehicle: an independent C++
implementation of the vehicle side of the mission protocol."""

from __future__ import annotations

import threading

from mavsdk import Configuration, Mavsdk
from mavsdk.plugins.mission_raw_server import MissionRawServer


class MavsdkVehicle:
    def __init__(self, system_id: int, gcs_port: int | None = None, url: str | None = None):
        """On udpout to a ground station's udpin `gcs_port`, or on any MAVSDK `url` (e.g. tcpin://...)."""
        self.system_id = system_id
        self._mavsdk = Mavsdk(Configuration.create_manual(system_id, 1, True))
        url = url or f"udpout://127.0.0.1:{gcs_port}"
        result = self._mavsdk.add_any_connection(url)
        if int(result) != 0:  # ConnectionResult.SUCCESS
            raise RuntimeError(f"MAVSDK could not open {url}: {result}")
        self._server = MissionRawServer(self._mavsdk.server_component())
        self._lock = threading.Lock()
        self._arrived = threading.Condition(self._lock)
        self.missions: list[list] = []
        self.results: list = []
        self.current_items: list[int] = []
        self.clears = 0
        self._server.subscribe_incoming_mission(self._on_mission)
        self._server.subscribe_clear_all(self._on_clear)
        self._server.subscribe_current_item_changed(self._on_current)

    def _on_mission(self, result, plan, _user_data) -> None:
        with self._lock:
            self.results.append(result)
            self.missions.append(list(plan.mission_items))
            self._arrived.notify_all()

    def _on_clear(self, _mission_type, _user_data) -> None:
        with self._lock:
            self.clears += 1

    def _on_current(self, item, _user_data) -> None:
        with self._lock:
            self.current_items.append(item.seq)

    def wait_for_missions(self, count: int, timeout_s: float) -> list[list]:
        with self._lock:
            self._arrived.wait_for(lambda: len(self.missions) >= count, timeout_s)
            return list(self.missions)

    def close(self) -> None:
        self._server.destroy()
        self._mavsdk.destroy()
