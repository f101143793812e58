"""kombu's filesystem transport (the server-less default broker) without its half-written messages.

kombu 5.7 writes a message by creating ``<time>_<uuid>.<queue>.msg`` and then writing into it, while a
consumer takes any ``.msg`` file it lists: a consumer that lists the file between the two reads it
empty, raises ``JSONDecodeError`` out of the worker's consume loop (the worker dies) and deletes the
message (seen in the test suite; https://github.com/celery/kombu/issues/1551). A publisher killed
between the two leaves an empty file that kills every worker that reads it.

Here a message is written under a name no consumer takes (``.part``) and renamed into place when
complete (``os.replace`` is atomic on one file system), so a ``.msg`` file is always whole; and a
``.msg`` that still does not decode (left by an older publisher, or a damaged disk) is moved to
``<processed folder>/unreadable/`` and logged, and the consumer goes on with the next message.
"""

from __future__ import annotations

import logging
import os
import shutil
import tempfile
import uuid
from queue import Empty
from time import monotonic

from kombu.exceptions import ChannelError
from kombu.transport import filesystem
from kombu.utils.encoding import bytes_to_str, str_to_bytes
from kombu.utils.json import dumps, loads

log = logging.getLogger(__name__)

#: where a message file that does not decode is kept, under the processed folder
UNREADABLE_FOLDER = "unreadable"


class Channel(filesystem.Channel):
    def _put(self, queue, payload, **kwargs):
        """Put ``payload`` on ``queue``: written in full under a ``.part`` name, then renamed."""
        name = f"{round(monotonic() * 1000)}_{uuid.uuid4()}.{queue}.msg"
        final = os.path.join(self.data_folder_out, name)
        partial = os.path.join(self.data_folder_out, f"part_{uuid.uuid4()}.part")
        try:
            with open(partial, "wb") as f:
                f.write(str_to_bytes(dumps(payload)))
            os.replace(partial, final)
        except OSError as exc:
            raise ChannelError(f"Cannot add file {final!r} to directory") from exc

    def _get(self, queue):
        """The next message of ``queue`` (kombu's order: file names sorted), skipping unreadable ones."""
        suffix = f"{queue}.msg"
        for filename in sorted(os.listdir(self.data_folder_in)):
            if filename.partition(".")[2] != suffix:
                continue
            taken_to = self.processed_folder if self.store_processed else tempfile.gettempdir()
            try:  # the move is the claim: of several consumers, one gets the file
                shutil.move(os.path.join(self.data_folder_in, filename), taken_to)
            except OSError:
                continue  # another consumer took it
            taken = os.path.join(taken_to, filename)
            try:
                with open(taken, "rb") as f:
                    payload = f.read()
            except OSError as exc:
                raise ChannelError(f"Cannot read file {taken!r} from queue.") from exc
            try:
                message = loads(bytes_to_str(payload))
            except ValueError:
                self._set_aside(taken, len(payload))
                continue
            if not self.store_processed:
                os.remove(taken)
            return message
        raise Empty()

    def _set_aside(self, taken: str, size_bytes: int) -> None:
        folder = os.path.join(self.processed_folder, UNREADABLE_FOLDER)
        os.makedirs(folder, exist_ok=True)
        shutil.move(taken, os.path.join(folder, os.path.basename(taken)))
        log.error("broker message %s (%d bytes) does not decode: set aside in %s", os.path.basename(taken),
                  size_bytes, folder)


class Transport(filesystem.Transport):
    Channel = Channel


#: the name Celery's ``broker_transport`` setting takes for it
TRANSPORT = f"{__name__}:Transport"
