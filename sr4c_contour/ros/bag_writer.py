"""
The recorder's bag writer: rosbags' rosbag2 MCAP writer with a cheap append and timed flushes.

:class:`McapBagWriter` wraps ``rosbags.rosbag2.Writer`` (version 9, MCAP storage), which opens
the bag, writes schemas, channels, chunks, the summary and ``metadata.yaml``. Two things are
added for a recorder that receives thousands of messages per second:

- :meth:`McapBagWriter.write` appends a message record to the pending chunk with one
  ``struct`` pack and does the same bookkeeping as ``Writer.write`` and the MCAP storage's
  ``write`` (message counts, time ranges, the chunk's message index, a new chunk past 1 MiB), so
  the file and ``metadata.yaml`` are byte for byte what rosbags writes
  (``test/ros/test_bag_writer.py``), at a fraction of the cost: rosbags builds each record
  from a ``BytesIO`` and five ``int.to_bytes`` calls, and checks the connection against a list.
- :meth:`McapBagWriter.flush` closes the pending chunk, flushes and fsyncs the file, so that a
  recorder killed afterwards has every message written so far on disk (``reindex`` rebuilds
  the summary); rosbags itself writes a chunk only when it is full.

Both rely on the MCAP storage's attributes (``chunk``, ``close_chunk``, ``bio``,
``channel_stats``), checked when the bag is opened, of the rosbags version requirements.txt pins.
"""

import os
import pathlib
import struct
from typing import Sequence

from rosbags.interfaces import Connection, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys.store import Typestore
from sr4c_contour.ros.errors import BagWriterError

MESSAGE_OPCODE = 0x05
CHUNK_LIMIT_BYTES = 2**20
"""rosbags closes a chunk once its uncompressed data exceed this (storage_mcap.McapWriter)."""
_MESSAGE_HEADER = struct.Struct('<BQHIQQ')  # opcode, record length, channel, sequence, 2 times
_RECORD_FIXED = 2 + 4 + 8 + 8  # channel id, sequence, log time, publish time
_STORAGE_ATTRIBUTES = ('chunk', 'close_chunk', 'bio', 'channel_stats', 'message_start_time',
                       'message_end_time')


class McapBagWriter:
    """A rosbag2 (v9, MCAP) bag written through rosbags, with :meth:`write` and :meth:`flush`."""

    def __init__(self, path: 'str | pathlib.Path') -> None:
        """
        Prepare a bag at path (created by :meth:`open`).

        :param path: the bag directory; must not exist.
        """
        self._writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._storage = None

    def open(self) -> None:
        """
        Create the bag directory and the MCAP file.

        :raises BagWriterError: if rosbags' MCAP storage lacks an attribute this class uses.
        """
        self._writer.open()
        storage = self._writer.storage
        missing = [name for name in _STORAGE_ATTRIBUTES if not hasattr(storage, name)]
        if missing or not hasattr(storage.chunk, 'msgs'):
            self._writer.abort()
            raise BagWriterError(
                f'rosbags {type(storage).__name__} has no {", ".join(missing or ["chunk.msgs"])}'
                ' (another rosbags version than requirements.txt pins?)')
        self._storage = storage

    def add_connection(self, topic: str, msgtype: str, *, typestore: Typestore,
                       offered_qos_profiles: Sequence[Qos] = ()) -> Connection:
        """
        Add a topic (rosbags ``Writer.add_connection``).

        :param topic: resolved topic name.
        :param msgtype: e.g. ``sensor_msgs/msg/JointState``.
        :param typestore: where the message definition and its hash come from.
        :param offered_qos_profiles: QoS stored in the metadata.
        :return: the connection to pass to :meth:`write`.
        """
        return self._writer.add_connection(topic, msgtype, typestore=typestore,
                                           offered_qos_profiles=offered_qos_profiles)

    def write(self, connection: Connection, timestamp: int, data: bytes) -> None:
        """
        Append one serialized message to the pending chunk (what rosbags' write does).

        :param connection: a connection returned by :meth:`add_connection`.
        :param timestamp: bag time in ns.
        :param data: the serialized (CDR) message.
        """
        writer, storage = self._writer, self._storage
        chunk = storage.chunk
        cid = connection.id
        if timestamp < writer.min_timestamp:
            writer.min_timestamp = timestamp
        if timestamp > writer.max_timestamp:
            writer.max_timestamp = timestamp
        if timestamp < storage.message_start_time:
            storage.message_start_time = timestamp
        if timestamp > storage.message_end_time:
            storage.message_end_time = timestamp
        if timestamp < chunk.message_start_time:
            chunk.message_start_time = timestamp
        if timestamp > chunk.message_end_time:
            chunk.message_end_time = timestamp
        writer.counts[cid] += 1
        storage.channel_stats[cid] += 1
        bio = chunk.bio
        chunk.msgs[cid].append((timestamp, bio.tell()))
        bio.write(_MESSAGE_HEADER.pack(MESSAGE_OPCODE, _RECORD_FIXED + len(data), cid, 0,
                                       timestamp, timestamp))
        bio.write(data)
        if bio.tell() > CHUNK_LIMIT_BYTES:
            storage.close_chunk()

    def flush(self) -> None:
        """Close the pending chunk (if it holds a message), flush and fsync the MCAP file."""
        storage = self._storage
        if storage.chunk.msgs:  # a chunk without messages would have no time range
            storage.close_chunk()
        storage.bio.flush()
        os.fsync(storage.bio.fileno())

    def close(self) -> None:
        """Write the last chunk, the MCAP summary and metadata.yaml (rosbags ``close``)."""
        self._writer.close()
        self._storage = None

    def abort(self) -> None:
        """Close the file without summary and metadata (rosbags ``abort``)."""
        self._writer.abort()
        self._storage = None
