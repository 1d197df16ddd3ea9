"""Benchmarks above the runtime packages (they may import any of them; nothing imports these).
`make bench` runs `flightcore.bench` (the flight core and per-package hooks) and then these."""
