"""Simulated vehicles implementing `flightcore.ports.Plant`.

* `thesis.ThesisPlant` — the thesis's 12-state Euler-angle model (Section 3.1.6, eqs 3.46-3.51),
  rotor speeds applied instantly.
* `rigid_body.RigidBodyPlant` — the "full" plant: quaternion attitude, body rates, Euler's
  equations (3.35-3.40), first-order rotor lag, optional linear and rotational drag.
* `disturbance` — external force/torque schedules (`thesis_disturbance()` is Section 6.2.3's).

Both plants integrate with fixed-step RK4 (substeps <= `max_step_s`, default 1 ms), take their
own (true) `VehicleParams`, and share one ground-contact rule (`_common.ground_contact`).
"""

from sitl.plant.disturbance import PulseDisturbance, SumDisturbance, thesis_disturbance
from sitl.plant.rigid_body import RigidBodyPlant
from sitl.plant.thesis import ThesisPlant

__all__ = ["PulseDisturbance", "RigidBodyPlant", "SumDisturbance", "ThesisPlant", "thesis_disturbance"]
