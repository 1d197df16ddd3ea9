"""Shipped airframe files (flightcore.airframe): `thesis` (Table 3.1) and `gazebo-classic-iris`."""
