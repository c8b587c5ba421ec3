"""Deployment: the one topology of services and the two launchers built from it
(``bivla up`` for local processes, ``docker-compose.yml`` for containers)."""
