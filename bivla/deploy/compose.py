"""``docker-compose.yml`` generated from the topology (one image for every Python service)."""

from __future__ import annotations

from typing import Any

from bivla.deploy.topology import DATA_DIR, ROUTER_PORT, ServiceSpec, topology

IMAGE = "bivla:latest"
ROUTER_IMAGE = "eclipse/zenoh:1.10.2"
CONTAINER_DATA = "/data"


def _service(spec: ServiceSpec) -> dict[str, Any]:
    env = {
        "BIVLA_ZENOH_MODE": "client",
        "BIVLA_ZENOH_CONNECT": f"tcp/router:{ROUTER_PORT}",
        "BIVLA_ZENOH_CONNECT_TIMEOUT_MS": "-1",
        **{k: v.replace(DATA_DIR, CONTAINER_DATA, 1) if v.startswith(DATA_DIR) else v
           for k, v in spec.env.items()},
    }
    service: dict[str, Any] = {
        "image": IMAGE,
        "build": {"context": ".", "args": {"TORCH_VARIANT": "${TORCH_VARIANT:-cpu}"}},
        "command": ["python", "-m", spec.module, *spec.args],
        "environment": env,
        "depends_on": {name: {"condition": "service_started" if name == "router"
                              else "service_healthy"} for name in spec.depends_on},
        "restart": "unless-stopped",
        "volumes": [f"bivla-data:{CONTAINER_DATA}"],
        "healthcheck": {
            "test": ["CMD", "python", "-m", "bivla.cli.main", "alive", spec.name],
            "interval": "10s", "timeout": "5s", "retries": 6, "start_period": "60s",
        },
    }
    if spec.name == "gateway":
        env["BIVLA_GATEWAY_HOST"] = "0.0.0.0"
        service["env_file"] = [".env"]
    if spec.ports:
        service["ports"] = list(spec.ports)
    return service


def compose_document(services: tuple[ServiceSpec, ...] | None = None) -> dict[str, Any]:
    """The compose file as data: the ``eclipse/zenoh`` router plus every Python service."""
    services = services or topology(checkpoint="/app/checkpoints/bi-vla-default")
    document: dict[str, Any] = {"services": {}, "volumes": {"bivla-data": {}}}
    for spec in services:
        if spec.name == "router":
            document["services"]["router"] = {
                "image": ROUTER_IMAGE,
                "command": ["--no-multicast-scouting", "-l", f"tcp/0.0.0.0:{ROUTER_PORT}"],
                "restart": "unless-stopped",
            }
        else:
            document["services"][spec.name] = _service(spec)
    return document
