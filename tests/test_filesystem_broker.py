"""The server-less broker (kombu's filesystem transport, ``backend.jobs.filesystem_transport``): a
consumer never sees a half-written message, and a message file that does not decode is set aside
instead of killing the worker's consume loop (kombu 5.7's own transport raises JSONDecodeError)."""

from __future__ import annotations

import json
import uuid

import pytest
from kombu import Connection
from kombu.transport import filesystem

from backend.jobs import filesystem_transport
from backend.jobs.filesystem_transport import TRANSPORT, UNREADABLE_FOLDER


@pytest.fixture
def folders(tmp_path):
    for sub in ("queue", "processed", "control"):
        (tmp_path / sub).mkdir()
    return tmp_path


def _connection(folders, transport=TRANSPORT) -> Connection:
    return Connection("filesystem://", transport=transport, transport_options={
        "data_folder_in": str(folders / "queue"), "data_folder_out": str(folders / "queue"),
        "processed_folder": str(folders / "processed"), "control_folder": str(folders / "control"),
        "store_processed": False})


def _queue_name() -> str:
    """A queue of its own per test: kombu's virtual transports keep the bindings they declared in
    class-level state, so a second connection of one process skips binding a queue name seen before."""
    return f"jobs{uuid.uuid4().hex[:8]}"


def _messages(folders) -> list[str]:
    return sorted(p.name for p in (folders / "queue").iterdir() if p.name.endswith(".msg"))


def _take(queue) -> dict:
    message = queue.get(timeout=1)
    message.ack()
    return message.payload


def test_a_message_appears_in_the_queue_only_when_written_in_full(folders, monkeypatch):
    seen_while_writing = []
    real_replace = filesystem_transport.os.replace

    def replace(src, dst):
        seen_while_writing.append(_messages(folders))
        real_replace(src, dst)

    monkeypatch.setattr(filesystem_transport.os, "replace", replace)
    with _connection(folders) as connection:
        queue = connection.SimpleQueue(_queue_name())
        queue.put({"job": 1})
        first = _messages(folders)
        queue.put({"job": 2})
        assert len(first) == 1 and seen_while_writing == [[], first]  # the second write saw only the first, whole
        assert sorted(_take(queue)["job"] for _ in range(2)) == [1, 2]  # one millisecond: either order
        queue.close()
    assert _messages(folders) == [] and not [p for p in (folders / "queue").iterdir() if p.suffix == ".part"]


def test_a_message_file_that_does_not_decode_is_set_aside_and_the_next_one_delivered(folders):
    with _connection(folders) as connection:
        queue = connection.SimpleQueue(_queue_name())
        queue.put({"job": 2})
        # what kombu's own publisher leaves when it is killed between creating and writing the file
        (folders / "queue" / ("0_empty." + _messages(folders)[0].partition(".")[2])).write_bytes(b"")
        assert len(_messages(folders)) == 2
        assert _take(queue) == {"job": 2}
        queue.close()
    unreadable = list((folders / "processed" / UNREADABLE_FOLDER).iterdir())
    assert [p.name.startswith("0_empty.") for p in unreadable] == [True] and unreadable[0].read_bytes() == b""


def test_kombus_own_transport_dies_on_that_file(folders):
    """Why the product does not use kombu's transport as it is (the failure the tests above guard)."""
    with _connection(folders, transport=filesystem.Transport) as connection:
        queue = connection.SimpleQueue(_queue_name())
        (folders / "queue" / f"0_empty.{queue.queue.name}.msg").write_bytes(b"")
        with pytest.raises(json.JSONDecodeError):
            queue.get(timeout=1)
        queue.close()


def test_the_product_broker_uses_it(tmp_path):
    """The embedded broker (no ``BROKER_URL``) takes this transport; a Redis URL keeps kombu's Redis."""
    from backend.core.config import get_settings
    from backend.jobs.broker import make_celery

    embedded = get_settings().model_copy(update={"broker_url": "filesystem://", "var_dir": tmp_path})
    assert embedded.embedded_broker
    with make_celery(embedded).connection_for_write() as connection:
        assert isinstance(connection.transport, filesystem_transport.Transport)
    redis = embedded.model_copy(update={"broker_url": "redis://127.0.0.1:6379/0"})
    assert make_celery(redis).conf.broker_transport is None
