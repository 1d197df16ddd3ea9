"""The flight core's external API: the vehicle port a ground-station protocol drives (`vehicle`:
modes, commands, missions, offboard setpoints, telemetry; split per protocol) and the parameter
store (`parameters`). mavlink_bridge implements the wire on top; nothing here knows MAVLink's
encoding."""
