"""Wiring of the language service: settings -> encoder -> session -> declarations -> run.

The only module of the service that imports zenoh (through :mod:`bivla.bus`).
"""

from __future__ import annotations

import logging
import sys
import threading
import time

from bivla import keys
from bivla.bus import BusSettings, Presence, RequestError, Service, open_session
from bivla.bus.rpc import Handler
from bivla.messages import EmbedReply, EmbedRequest, Message
from services.language.cache import EmbeddingCache
from services.language.encoders import EncoderOptions, create_encoder
from services.language.errors import InvalidTextError
from services.language.service import LanguageService
from services.language.settings import LanguageSettings
from services.language.validation import TextLimits

log = logging.getLogger(__name__)
SERVICE_NAME = "language"
QUERY_WORKERS = 2  # a cache hit is answered while another request is being encoded


def build_service(settings: LanguageSettings) -> LanguageService:
    """Load the configured encoder (once; seconds) and wrap it in a :class:`LanguageService`.

    Raises:
        UnknownEncoderError, MissingWeightsError, EncoderLoadError: see
            :func:`~services.language.encoders.create_encoder`.
    """
    options = EncoderOptions(
        model=settings.model,
        allow_download=settings.allow_download,
        device=settings.device,
        torch_threads=settings.torch_threads,
    )
    encoder = create_encoder(settings.encoder, options)
    limits = TextLimits(max_texts=settings.max_texts, max_chars=settings.max_chars)
    return LanguageService(encoder, EmbeddingCache(settings.cache_size), limits)


def _embed_handler(service: LanguageService) -> Handler:
    def handle(request: Message, key: str) -> EmbedReply:
        if not isinstance(request, EmbedRequest):
            raise RequestError(f"expected an embed_request, got {request.TYPE!r}")
        try:
            return service.embed(request)
        except InvalidTextError as exc:
            raise RequestError(str(exc), code="bad_request") from None

    return handle


def _announce(service: LanguageService, ready_s: float, warm_ms: float) -> None:
    encoder = service.encoder
    print(
        f"bivla language: serving encoder {encoder.name} ({encoder.model}, {encoder.dim}-d), "
        f"ready in {ready_s:.1f} s (warm-up {warm_ms:.0f} ms)",
        file=sys.stderr,
        flush=True,
    )


def serve(
    settings: LanguageSettings,
    bus: BusSettings,
    stop: threading.Event,
    *,
    service: LanguageService | None = None,
    ready: threading.Event | None = None,
) -> None:
    """Serve ``bivla/language/embed`` until ``stop``.

    The encoder is loaded (unless ``service`` is given) and warmed up before the session opens,
    so the liveliness token ``bivla/alive/language/<id>`` appearing means "ready to answer fast".
    """
    start = time.perf_counter()
    service = service or build_service(settings)
    warm_ms = service.warm_up()
    with open_session(bus) as session:
        with (
            Service(
                session,
                keys.LANGUAGE_EMBED,
                EmbedRequest,
                _embed_handler(service),
                workers=QUERY_WORKERS,
            ),
            Presence(session, SERVICE_NAME) as presence,
        ):
            _announce(service, time.perf_counter() - start, warm_ms)
            if ready is not None:
                ready.set()
            while not stop.wait(0.25):
                presence.beat()
            log.info("stopping")
    log.info("stopped: session closed")
