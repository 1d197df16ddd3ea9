"""GoPro HERO9 Black and later over Open GoPro: BLE commands (`protocol`), Wi-Fi AP HTTP media,
the `Camera` backend (`backend`), a bleak transport for real cameras (`bleak_ble`, the `gopro`
extra) and a loopback fake HERO9 for tests and the bench (`fake`)."""
