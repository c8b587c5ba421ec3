# Minimal until the deployment issue: the router every service connects to.
# Services run in client mode with BIVLA_ZENOH_CONNECT=tcp/router:7447 (multicast does not
# cross Docker networks).
services:
  router:
    image: eclipse/zenoh:1.10.2
    command: ["--no-multicast-scouting", "-l", "tcp/0.0.0.0:7447"]
    ports:
      - "127.0.0.1:7447:7447"
    restart: unless-stopped
