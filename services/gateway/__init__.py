"""Gateway: the operator's HTTP API (FastAPI), live events (SSE), cameras and a web page.

Run it with ``python -m services.gateway`` or ``bivla gateway``. Only :mod:`.zenoh_bridge`
and :mod:`.app` (through the bridge) touch zenoh; :mod:`.state` and :mod:`.catalog` are pure.
"""
