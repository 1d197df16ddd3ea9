"""The simulator side of wheatcopter: simulated vehicles and the `sitl run` MAVLink vehicle app.

* `plant/` — the true vehicle (`flightcore.ports.Plant`): thesis and rigid-body plants, disturbances.
* `sensors`, `wind` — IMU/GPS/baro/mag with PX4-SITL noise; mean wind and gusts as drag.
* `lockstep` — the deterministic integer-tick clock and the wall-clock pacer (`--speed`).
* `config`, `cli` — what `sitl run` is asked to simulate (PX4 SITL port layout) and its arguments.
* `app` — the vehicle: plant + sensors + EKF + commander + controller + `mavlink_bridge.VehicleServer`.
* `flight_log`, `missions` — the flight-core log and the missions the tests and benchmarks fly
  (`benchmarks.sitl_run` measures the real-time factor `sitl run` reaches, for `make bench`).

Dependencies point one way: sitl -> flightcore, mavlink_bridge (flightcore never imports sitl).
"""
