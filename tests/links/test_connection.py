"""Routing decisions of MavlinkConnection, fed real MAVLink frames (packed and parsed by pymavlink)
without sockets: which HEARTBEAT names a vehicle's endpoint."""

import pytest

from links.connection import ConnectionSettings, MavlinkConnection, Received
from links.mavlink_dialect import get_dialect

D = get_dialect()
MAV_TYPE_FIXED_WING, MAV_TYPE_GIMBAL, MAV_TYPE_ONBOARD_CONTROLLER = 1, 26, 18
MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_INVALID = 3, 8
GIMBAL_COMPONENT, COMPANION_COMPONENT = 154, 191


def _frame(message, system_id: int, component_id: int):
    """The message as it arrives: packed by a sender with these ids, parsed back."""
    sender = D.MAVLink(None, srcSystem=system_id, srcComponent=component_id)
    parsed = D.MAVLink(None).parse_buffer(bytearray(message.pack(sender)))
    assert parsed and len(parsed) == 1
    return parsed[0]


def _heartbeat(system_id: int, component_id: int, vehicle_type: int, autopilot: int):
    return _frame(
        D.MAVLink_heartbeat_message(vehicle_type, autopilot, 0, 0, D.MAV_STATE_ACTIVE, 3), system_id, component_id
    )


def _deliver(connection: MavlinkConnection, message, address=("127.0.0.1", 14555), received_s: float = 0.0) -> None:
    connection._dispatch(Received(message, 0, received_s, address))


@pytest.fixture
def connection():
    # Never opened: no sockets, no threads; only the dispatch logic is exercised.
    return MavlinkConnection(ConnectionSettings(("udpin:127.0.0.1:0",)))


def test_a_gimbal_heartbeat_does_not_replace_the_autopilot_endpoint(connection):
    _deliver(connection, _heartbeat(5, 1, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA))
    _deliver(connection, _heartbeat(5, GIMBAL_COMPONENT, MAV_TYPE_GIMBAL, MAV_AUTOPILOT_INVALID), ("10.0.0.9", 1))
    endpoint = connection.vehicles()[5]
    assert (endpoint.component_id, endpoint.vehicle_type, endpoint.autopilot, endpoint.address) == (
        1,
        MAV_TYPE_FIXED_WING,
        MAV_AUTOPILOT_ARDUPILOTMEGA,
        ("127.0.0.1", 14555),
    )


def test_a_companion_computer_alone_is_not_a_vehicle(connection):
    _deliver(connection, _heartbeat(6, COMPANION_COMPONENT, MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID))
    assert 6 not in connection.vehicles()
    assert connection.wait_for_vehicles([6], 0.05) == {}
    _deliver(connection, _heartbeat(6, 1, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA))
    assert connection.wait_for_vehicles([6], 0.05)[6].component_id == 1


def test_component_1_is_preferred_among_autopilot_components(connection):
    _deliver(connection, _heartbeat(7, 2, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA))
    assert connection.vehicles()[7].component_id == 2  # the only autopilot heard so far
    _deliver(connection, _heartbeat(7, 1, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA))
    _deliver(connection, _heartbeat(7, 2, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA))
    assert connection.vehicles()[7].component_id == 1
    # The same component may move (a new address after a link change), once its old address has been silent
    # for the takeover time; before that the new address is another sender using its id.
    takeover_s = connection.settings.address_takeover_after_s
    _deliver(
        connection,
        _heartbeat(7, 1, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA),
        ("127.0.0.1", 14600),
        received_s=takeover_s - 0.5,
    )
    assert connection.vehicles()[7].address == ("127.0.0.1", 14555)
    _deliver(
        connection,
        _heartbeat(7, 1, MAV_TYPE_FIXED_WING, MAV_AUTOPILOT_ARDUPILOTMEGA),
        ("127.0.0.1", 14600),
        received_s=takeover_s + 0.1,
    )
    assert connection.vehicles()[7].address == ("127.0.0.1", 14600)


def test_only_requests_for_our_system_and_component_reach_a_protocol(connection):
    ours = (connection.settings.gcs_system_id, connection.settings.gcs_component_id)  # 255, 190
    with connection.inbox(5, ["MISSION_REQUEST_INT"]) as inbox:
        for seq, (target_system, target_component) in enumerate(
            [ours, (ours[0], 0), (0, 0), (ours[0], 191), (254, ours[1]), (254, 0)]
        ):
            _deliver(
                connection, _frame(D.MAVLink_mission_request_int_message(target_system, target_component, seq, 0), 5, 1)
            )
        arrived = []
        while (message := inbox.get(0.0)) is not None:
            arrived.append(message.seq)
    # 3: another ground station's component on our system id; 4 and 5: another system.
    assert arrived == [0, 1, 2]
