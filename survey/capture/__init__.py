"""Taking the survey's photos: the `Camera` port and its backends, geotags, the companion's durable
capture queue, and `survey capture` (the companion process).

Layout (one module per concept):

- `port`      the `Camera` interface (configure, trigger -> `Shot`, fetch file, status, close) and
              the records it deals in; backends: `sim` (renders the georeferenced synthetic field),
              `gopro` (HERO9+ over Open GoPro BLE + Wi-Fi AP HTTP), `mavlink_camera` (a Camera
              Protocol v2 component on the vehicle's link);
- `geotag`    pose history interpolated at the trigger time, companion/autopilot/UTC clock maps;
- `exif`      EXIF GPS written into a copy of the photo without re-encoding; Pix4D / ODM sidecars;
- `queue`     the SQLite (WAL) queue: every capture recorded before anything else happens to it;
- `uploader`  posts to `survey serve` with retry and backoff, exactly once per capture;
- `component` the companion as a MAVLink camera component (CAMERA_INFORMATION of the real HERO9);
- `process`   `survey capture`: the loop that ties them together.
"""
