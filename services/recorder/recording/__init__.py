"""The recorder service: settings, raw logs, start-up recovery, the background writer, the
recorder's logic and the process (``python -m services.recorder``)."""
