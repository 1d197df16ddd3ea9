"""Tools that need the repository: report and docs generators (`tools.reports`, `tools.docs`), code
generators and demos. They sit above the runtime packages (flightcore, sitl, mavlink_bridge, survey),
may import any of them, and are not part of the installed wheel: they write into docs/ and read
docs/templates/ of a checkout."""
