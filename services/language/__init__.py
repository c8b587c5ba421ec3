"""Language service: text -> L2-normalised embedding (SigLIP, MiniLM, DistilBERT) over Zenoh.

Run it with ``python -m services.language`` or ``bivla language serve``; embed locally with
``bivla embed TEXT...``. Logic modules here never import zenoh; only :mod:`.main` does.
"""
