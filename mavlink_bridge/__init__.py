"""mavlink_bridge: the MAVLink side of a PX4-compatible vehicle, pure protocol on pymavlink.

It implements the wire for the flight core's vehicle port and parameter store (flightcore.api,
the only thing of ours it imports; the flight core never imports the bridge). The vehicle
implements `flightcore.api.vehicle.VehicleBackend` (split per protocol: each service takes the
ports it uses); the app builds a `server.VehicleServer` over UDP links and calls `poll(now_s)`
from its own clock:

    from mavlink_bridge.connection import px4_sitl_links
    from mavlink_bridge.server import VehicleServer

    links = px4_sitl_links(instance=0, gcs_port=14550, api_port=14540, signing_key=None)
    with VehicleServer(backend, links, tlog="out/flight.tlog") as server:
        while running:
            server.poll(sim_time_s)          # non-blocking; no sleeps, no wall clock
        print(server.counters()["bad_frames"])

Modules, one concept each:
    connection  UDP links (PX4 SITL port layout), one MAVLink encoder per link, peers, bad frames
    signing     MAVLink 2 signing keys and the per-link accept/reject-unsigned policy
    heartbeat   HEARTBEAT base_mode/custom_mode/system_status, 1 Hz + extra beat on change
    telemetry   stream builders from VehicleTelemetry, PX4 default rates, AUTOPILOT_VERSION
    commands    COMMAND_LONG/INT + SET_MODE -> backend, one ACK each, retry de-duplication
    mission     mission upload/download/clear/set-current state machine (fence/rally empty)
    params      the parameter protocol over flightcore's ParamStore (PX4 byte-wise INT32)
    offboard    SET_POSITION_TARGET_* / SET_ATTITUDE_TARGET -> OffboardSetpoint
    camera      camera component 100 (CAMERA_INFORMATION, CAMERA_IMAGE_CAPTURED, ...)
    tlog        .tlog writer (both directions, every link)
    server      VehicleServer: composes the above
"""
