"""Queryables served on a worker thread, and typed requests with error replies."""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

import zenoh

from bivla.bus.inbox import Inbox, InboxStats, Overflow
from bivla.codec import decode, encode
from bivla.errors import DecodeError, NoReplyError, RemoteError, RequestError
from bivla.messages import ErrorReply, Message, fit_text

log = logging.getLogger(__name__)


ZENOH_TIMEOUT = b"Timeout"
"""The error reply Zenoh itself sends when a matching queryable did not answer in time (its
process stopped or hung): no reply, not the service's refusal."""

Handler = Callable[[Message, str], Message]
"""``handler(request, key) -> reply``: ``key`` is the concrete key that was queried."""


class Service:
    """A queryable whose requests are decoded and answered on worker threads.

    Requests are decoded as ``request_type``; an empty payload stands for ``request_type()``
    when every field has a default (e.g. :class:`~bivla.messages.Empty`). A handler returns
    the reply message or raises :class:`RequestError`; a malformed request gets
    ``bad_request``, a handler crash ``internal``, a full queue ``busy``. The service never
    dies of a request.
    """

    def __init__(
        self,
        session: zenoh.Session,
        key_expr: str,
        request_type: type[Message],
        handler: Handler,
        *,
        workers: int = 1,
        capacity: int = 64,
        complete: bool = True,
    ) -> None:
        self.key_expr = key_expr
        self._type = request_type
        self._handler = handler
        self._inbox: Inbox[zenoh.Query] = Inbox(capacity, Overflow.REJECT_NEW)
        self._threads = [
            threading.Thread(target=self._run, name=f"rpc:{key_expr}:{i}", daemon=True)
            for i in range(workers)
        ]
        for thread in self._threads:
            thread.start()
        self._queryable = session.declare_queryable(key_expr, self._on_query, complete=complete)

    @property
    def stats(self) -> InboxStats:
        return self._inbox.stats

    def _on_query(self, query: zenoh.Query) -> None:
        if not self._inbox.push(query):
            _reply_error(query, "busy", f"{self.key_expr} is busy; try again")

    def _run(self) -> None:
        while True:
            query = self._inbox.pop()
            if query is None:
                if self._inbox.closed:
                    return
                continue
            try:
                self._answer(query)
            finally:
                query.drop()

    def _answer(self, query: zenoh.Query) -> None:
        key = str(query.key_expr)
        try:
            request = self._decode(query)
        except DecodeError as exc:
            self.stats.malformed += 1
            _reply_error(query, "bad_request", str(exc))
            return
        try:
            reply = self._handler(request, key)
        except RequestError as exc:
            _reply_error(query, exc.code, str(exc))
            return
        except Exception as exc:
            self.stats.failed += 1
            log.exception("handler of %s failed", key)
            _reply_error(query, "internal", f"{type(exc).__name__}: {exc}")
            return
        query.reply(key, encode(reply))
        self.stats.delivered += 1

    def _decode(self, query: zenoh.Query) -> Message:
        payload = query.payload
        if payload is None or len(payload) == 0:
            # No payload means "all defaults", for request types that have them all.
            try:
                return self._type()
            except TypeError:
                raise DecodeError(
                    f"{self.key_expr} needs a {self._type.TYPE!r} payload, got none"
                ) from None
        return decode(payload.to_bytes(), self._type)

    def close(self, timeout: float = 1.0) -> None:
        self._queryable.undeclare()
        self._inbox.close()
        for thread in self._threads:
            thread.join(timeout)

    def __enter__(self) -> Service:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _reply_error(query: zenoh.Query, code: str, message: str) -> None:
    query.reply_err(encode(ErrorReply(code=code, message=fit_text(message))))


def request(
    session: zenoh.Session,
    key: str,
    message: Message | None,
    reply_type: type[Message],
    timeout: float = 2.0,
) -> Message:
    """Query ``key`` with ``message`` and return the first reply, decoded as ``reply_type``.

    Raises:
        RemoteError: the service answered with an error reply.
        NoReplyError: nobody answered within ``timeout`` s.
        DecodeError: the reply could not be decoded.
    """
    payload = None if message is None else encode(message)
    replies = session.get(key, payload=payload, timeout=timeout)
    no_reply = NoReplyError(f"no reply from {key} within {timeout:g} s: is its service running?")
    for reply in replies:
        if reply.ok is not None:
            return decode(reply.ok.payload.to_bytes(), reply_type)
        error = reply.err.payload.to_bytes()
        if error == ZENOH_TIMEOUT:
            raise no_reply  # a queryable is declared but its process did not answer (hung)
        raise _remote_error(key, error)
    raise no_reply


def _remote_error(key: str, payload: bytes) -> RemoteError:
    try:
        error = decode(payload, ErrorReply)
    except DecodeError:
        return RemoteError(key, "unknown", payload[:200].decode("utf-8", "replace"))
    return RemoteError(key, error.code, error.message)
