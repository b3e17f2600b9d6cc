"""Software-in-the-loop kinematic simulator: curvature-bounded aircraft that speak real MAVLink.

Modules, one job each (pure ones first):
- kinematics: the unicycle and its turn-rate limit; guidance: line and circle following laws;
- mission_items, navigator: stored mission items and how they are flown; route_mission: the mother's
  route as a mission; aircraft: state + mode + navigator; recovery: captures and the event log;
- scenario, config: inputs; geodesy: a vehicle's lat/lon, over links.geodesy, that never refuses;
- mission_protocol, vehicle_link, endpoint, lossy_link: the MAVLink side (no physics); mavlink_message:
  the type of a received pymavlink message;
- simulator: the stepping loop, `SimulatorProcess` (background thread) and `run_simulator`.
"""
