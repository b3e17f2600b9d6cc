"""The MAVLink ground side: the only package that imports pymavlink (through links.mavlink_dialect).

One module per capability, each with its own error type, all of them derived from links.errors.LinksError
(and each keeping its builtin base, ValueError, RuntimeError or LookupError):
- geodesy: lat/lon/alt <-> the planner's local east/north plane (GeodesyError)
- connection: links, routing, vehicle discovery, signing (MavlinkConnectionError)
- telemetry: the registry of vehicles and their latest state (TelemetryError)
- mission_items / mission_encoding: planner paths <-> mission items in profiles (EncodingError)
- mission_files: QGroundControl .plan and QGC WPL 110 files (MissionFileError)
- mission_protocol: upload/download/clear/set current/AUTO with one vehicle (MissionProtocolError)
- mission_upload: concurrent delivery to many vehicles, one result each
- mother_route: the mother's mission as a planner route, and where she is on it (MotherRouteError)
- plan_paths: the fields of a plan file that encoding and upload need (PlanFileError)
- tlog: telemetry logs, .tlog files written (rotated) and read (TlogError)
- tlog_replay: a tlog sent again over a link as a MAVLink source (ReplayError)
- tlog_missions: the vehicles' missions as downloaded in a tlog, and a replay's answers to mission downloads
"""
