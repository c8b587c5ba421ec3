"""The set of services of a bivla deployment, defined once.

``bivla up`` starts these as local processes; ``docker-compose.yml`` is generated from the same
definitions (``bivla compose``), and a test checks that the committed file matches.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Final

ROUTER_PORT: Final = 7447
GATEWAY_PORT: Final = 8080
DEFAULT_CHECKPOINT: Final = "checkpoints/bi-vla-default"
DATA_DIR: Final = "data"


@dataclass(frozen=True)
class ServiceSpec:
    """One service of the deployment.

    Attributes:
        name: service name; also the liveliness service it declares (``bivla/alive/{name}``),
            except for the router, which declares none.
        module: run as ``python -m <module>``.
        args: command-line arguments after the module.
        env: settings as environment variables (the service's own ``BIVLA_*`` prefix).
        depends_on: services that must be up first.
        ports: ``host:container`` ports published by docker compose (loopback only).
    """

    name: str
    module: str
    args: tuple[str, ...] = ()
    env: dict[str, str] = field(default_factory=dict)
    depends_on: tuple[str, ...] = ()
    ports: tuple[str, ...] = ()

    @property
    def declares_token(self) -> bool:
        return self.name != "router"


def topology(
    checkpoint: str = DEFAULT_CHECKPOINT,
    data_dir: str = DATA_DIR,
    clock: str = "realtime",
    encoder: str = "minilm",
) -> tuple[ServiceSpec, ...]:
    """The services in start order. Paths are relative to the working directory."""
    recordings = str(Path(data_dir) / "recordings")
    return (
        ServiceSpec(
            "router", "bivla.cli.main", ("router", "--listen", f"tcp/0.0.0.0:{ROUTER_PORT}")
        ),
        ServiceSpec(
            "language",
            "services.language",
            env={"BIVLA_LANGUAGE_ENCODER": encoder},
            depends_on=("router",),
        ),
        ServiceSpec(
            "policy", "services.policy", ("--checkpoint", checkpoint), depends_on=("router",)
        ),
        ServiceSpec(
            "robot", "services.controller", env={"BIVLA_ROBOT_CLOCK": clock}, depends_on=("router",)
        ),
        ServiceSpec(
            "recorder",
            "services.recorder",
            env={"BIVLA_RECORDER_ROOT": recordings},
            depends_on=("router",),
        ),
        ServiceSpec(
            "gateway",
            "services.gateway",
            depends_on=("router", "robot", "language"),
            ports=(f"127.0.0.1:{GATEWAY_PORT}:{GATEWAY_PORT}",),
        ),
    )
