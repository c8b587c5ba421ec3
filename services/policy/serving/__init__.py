"""The policy server: its settings, its logic (no zenoh) and its wiring (``python -m
services.policy``; flags in :mod:`services.policy.serve_cli`)."""
