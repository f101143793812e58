"""``Idempotency-Key`` on POST: a retried request returns the first response and creates nothing twice.

Keys are scoped to the caller's credentials. The first request with a key reserves it (a unique row),
so a concurrent duplicate gets 409 instead of running twice; a successful (2xx) response is stored and
replayed with ``Idempotent-Replayed: true``; a failed one frees the key so the client can retry. Reusing
a key for a different request is 422.
"""

from __future__ import annotations

import hashlib
import json

from sqlalchemy import delete
from sqlalchemy.exc import IntegrityError
from starlette.concurrency import run_in_threadpool
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from backend.db.models import IdempotencyRecord
from backend.db.session import session_scope

HEADER = b"idempotency-key"
MAX_KEY_LENGTH = 200


class Idempotency:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        headers = dict(scope.get("headers") or []) if scope["type"] == "http" else {}
        key_bytes = headers.get(HEADER)
        if scope["type"] != "http" or scope["method"] != "POST" or key_bytes is None:
            await self.app(scope, receive, send)
            return
        key = key_bytes.decode("latin-1").strip()
        if not key or len(key) > MAX_KEY_LENGTH:
            await _json(send, 422, f"Idempotency-Key: must be 1–{MAX_KEY_LENGTH} characters")
            return
        body = await _read_body(receive)
        credentials = headers.get(b"authorization", b"") + b"|" + headers.get(b"x-api-key", b"")
        record_scope = hashlib.sha256(credentials).hexdigest()
        method_path = f"POST {scope['path']}?{scope.get('query_string', b'').decode('latin-1')}"
        request_sha = hashlib.sha256(method_path.encode() + b"\n" + body).hexdigest()

        existing = await run_in_threadpool(_reserve, record_scope, key, method_path, request_sha)
        if existing is not None:
            if existing.request_sha256 != request_sha:
                await _json(send, 422, "Idempotency-Key: this key was already used for a different request")
            elif existing.status_code is None:
                await _json(send, 409, "Idempotency-Key: a request with this key is still being processed")
            else:
                await _replay(send, existing)
            return

        captured: dict = {"status": 500, "headers": [], "body": b""}

        async def replay_receive() -> Message:
            return {"type": "http.request", "body": body, "more_body": False}

        async def capture_send(message: Message) -> None:
            if message["type"] == "http.response.start":
                captured["status"], captured["headers"] = message["status"], message.get("headers", [])
            elif message["type"] == "http.response.body":
                captured["body"] += message.get("body", b"")
            await send(message)

        try:
            await self.app(scope, replay_receive, capture_send)
        finally:
            await run_in_threadpool(_settle, record_scope, key, captured)


async def _read_body(receive: Receive) -> bytes:
    chunks, more = [], True
    while more:
        message = await receive()
        chunks.append(message.get("body", b""))
        more = message.get("more_body", False)
    return b"".join(chunks)


def _reserve(scope: str, key: str, method_path: str, request_sha: str) -> IdempotencyRecord | None:
    """Reserve the key; None when reserved now, else the earlier record."""
    try:
        with session_scope() as session:
            session.add(IdempotencyRecord(scope=scope, key=key, method_path=method_path, request_sha256=request_sha))
        return None
    except IntegrityError:
        with session_scope() as session:
            record = session.get(IdempotencyRecord, (scope, key))
            if record is None:  # freed meanwhile by a failed first attempt: try once more
                session.add(IdempotencyRecord(scope=scope, key=key, method_path=method_path,
                                              request_sha256=request_sha))
                return None
            session.expunge(record)
            return record


def _settle(scope: str, key: str, captured: dict) -> None:
    with session_scope() as session:
        if 200 <= captured["status"] < 300:
            record = session.get(IdempotencyRecord, (scope, key))
            if record is not None:
                record.status_code, record.response_body = captured["status"], captured["body"]
                record.response_type = dict(captured["headers"]).get(b"content-type", b"").decode("latin-1")
        else:
            session.execute(delete(IdempotencyRecord).where(IdempotencyRecord.scope == scope,
                                                            IdempotencyRecord.key == key))


async def _replay(send: Send, record: IdempotencyRecord) -> None:
    body = record.response_body or b""
    await send({"type": "http.response.start", "status": record.status_code, "headers": [
        (b"content-type", (record.response_type or "application/json").encode()),
        (b"content-length", str(len(body)).encode()), (b"idempotent-replayed", b"true")]})
    await send({"type": "http.response.body", "body": body})


async def _json(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
