"""
``reindex``: rebuild a bag whose recorder never closed it (SIGKILL, power cut, full disk).

A recorder killed before it closed its bag leaves an MCAP file without summary and footer, and
no ``metadata.yaml``: rosbags and the mcap summary reader refuse it, although every chunk that
reached the file is intact. Like ``ros2 bag reindex``, :func:`reindex` rebuilds what readers
need from what was written, by streaming the MCAP files: schemas, channels (with their offered
QoS) and messages are read record by record up to the first incomplete one (the chunk the
recorder was writing when it died), and written again, raw, through ``rosbags.rosbag2.Writer``
(version 9, MCAP), which gives the file its summary and footer and writes ``metadata.yaml``
exactly as rosbags writes it for a closed bag (message counts, start and duration, offered QoS,
type description hashes computed from the recorded definitions). Bag times and serialized bytes
are kept unchanged. The new MCAP file replaces the old ones only once it is complete; then
``metadata.yaml`` is put in place.

A bag that already has ``metadata.yaml`` and whose MCAP files have a footer is complete and is
left alone (``force=True`` rebuilds it anyway). Do not reindex a bag that is still being written.

Exit codes of ``reindex BAG_DIR [BAG_DIR ...]``: 0 when every bag is complete or was rebuilt,
2 for a bag that cannot be rebuilt (not a directory, no MCAP file, no complete chunk).
"""

import argparse
from dataclasses import dataclass
import os
import pathlib
import shutil
import sys
from typing import Iterator, Sequence

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.interfaces import Connection
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import get_types_from_idl, get_types_from_msg, get_typestore, Stores
from sr4c_contour.analysis.bag_reader import bag_message_counts, BagError
from sr4c_contour.analysis.errors import ReindexError

MCAP_MAGIC = b'\x89MCAP0\r\n'
FOOTER_LENGTH = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary start, offset start, crc
IDL_SEPARATOR = '=' * 80 + '\n'
EXIT_OK = 0
EXIT_BAD_INPUT = 2


@dataclass(frozen=True)
class ReindexResult:
    """What :func:`reindex` did to one bag."""

    bag_dir: pathlib.Path
    rebuilt: bool
    """False when the bag was complete and left alone."""
    source_files: tuple[str, ...]
    """The MCAP files read (names in the bag directory)."""
    message_counts: dict[str, int]
    """Messages per topic in the bag afterwards (of the files read, when rebuilt)."""
    truncated_files: tuple[str, ...]
    """Source files that ended inside a record or without a footer (the recorder's crash)."""

    @property
    def message_count(self) -> int:
        """Messages in the bag afterwards."""
        return sum(self.message_counts.values())


def has_footer(path: pathlib.Path) -> bool:
    """
    Tell whether an MCAP file ends with a footer record and the closing magic.

    :param path: the file.
    :return: True for a file closed by its writer.
    """
    size = path.stat().st_size
    if size < len(MCAP_MAGIC) * 2 + FOOTER_LENGTH:
        return False
    with open(path, 'rb') as stream:
        stream.seek(size - len(MCAP_MAGIC) - FOOTER_LENGTH)
        tail = stream.read()
    return tail[0] == 0x02 and tail[-len(MCAP_MAGIC):] == MCAP_MAGIC


def is_complete(bag_dir: pathlib.Path) -> bool:
    """
    Tell whether a bag directory has metadata.yaml and only footed MCAP files.

    :param bag_dir: the bag directory.
    :return: True when readers can open it as it is.
    """
    files = sorted(bag_dir.glob('*.mcap'))
    return (bag_dir / 'metadata.yaml').is_file() and bool(files) and all(map(has_footer, files))


def _stream_records(path: pathlib.Path) -> Iterator[object]:
    """Yield the records of an MCAP file up to the first incomplete or unreadable one."""
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, validate_crcs=True)
        try:
            yield from reader.records
        except (McapError, ValueError, EOFError, UnicodeDecodeError):
            return  # the record the writer was in when it stopped: nothing after it is whole


def _rihs01(msgtype: str, encoding: str, text: str) -> str:
    """Return the type description hash of a recorded definition (as rosbags' readers do)."""
    store = get_typestore(Stores.EMPTY)
    if encoding == 'ros2msg':
        store.register(get_types_from_msg(text, msgtype))
    elif text.startswith(IDL_SEPARATOR + 'IDL: '):
        for part in text.split(IDL_SEPARATOR)[1:]:
            store.register(get_types_from_idl(part.split('\n', 1)[1]))
    else:
        store.register(get_types_from_idl(text))
    return store.hash_rihs01(msgtype)


class _Rebuild:
    """Copy the readable records of MCAP files into a rosbags Writer."""

    def __init__(self, writer: Writer) -> None:
        self._writer = writer
        self._connections: dict[tuple, Connection] = {}
        self.counts: dict[str, int] = {}

    def copy(self, path: pathlib.Path) -> bool:
        """
        Copy one file; return whether it ended with its footer.

        :param path: an MCAP file of the bag.
        :return: True when the file was closed by its writer.
        :raises ReindexError: for a message on a channel or schema the file never defined.
        """
        schemas: dict[int, Schema] = {}
        channels: dict[int, Connection] = {}
        footer = False
        for record in _stream_records(path):
            if isinstance(record, Message):
                connection = channels.get(record.channel_id)
                if connection is None:
                    raise ReindexError(f'{str(path)!r}: a message on channel {record.channel_id}, '
                                       'which the file never defines')
                self._writer.write(connection, record.log_time, record.data)
                self.counts[connection.topic] += 1
            elif isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = self._connection(path, record, schemas)
            elif isinstance(record, Footer):
                footer = True
        return footer

    def _connection(self, path: pathlib.Path, channel: Channel,
                    schemas: dict[int, Schema]) -> Connection:
        schema = schemas.get(channel.schema_id)
        if schema is None:
            raise ReindexError(f'{str(path)!r}: channel {channel.topic!r} refers to schema '
                               f'{channel.schema_id}, which the file never defines')
        text = schema.data.decode()
        qos_text = channel.metadata.get('offered_qos_profiles', '')
        key = (channel.topic, schema.name, text, qos_text, channel.message_encoding)
        if key not in self._connections:
            self._connections[key] = self._writer.add_connection(
                channel.topic, schema.name, msgdef=text,
                rihs01=_rihs01(schema.name, schema.encoding, text),
                serialization_format=channel.message_encoding,
                offered_qos_profiles=parse_qos(qos_text) if qos_text else ())
            self.counts.setdefault(channel.topic, 0)
        return self._connections[key]


def reindex(bag_dir: 'str | pathlib.Path', *, force: bool = False) -> ReindexResult:
    """
    Rebuild the MCAP summary and metadata.yaml of a bag from what its MCAP files hold.

    :param bag_dir: the bag directory (``*.mcap``, with or without ``metadata.yaml``).
    :param force: rebuild even a complete bag.
    :return: what was read and what the bag holds now.
    :raises ReindexError: if the directory is missing, has no MCAP file, or no complete chunk
        (nothing a reader could use).
    """
    bag_dir = pathlib.Path(bag_dir)
    if not bag_dir.is_dir():
        raise ReindexError(f'bag {str(bag_dir)!r} is not a directory; expected a rosbag2 bag '
                           'directory with .mcap files')
    sources = sorted(bag_dir.glob('*.mcap'))
    if not sources:
        found = ', '.join(sorted(p.name for p in bag_dir.iterdir())) or 'nothing'
        raise ReindexError(f'bag {str(bag_dir)!r} has no .mcap file (found: {found})')
    names = tuple(p.name for p in sources)
    if is_complete(bag_dir) and not force:
        return ReindexResult(bag_dir, False, names, bag_message_counts(bag_dir), ())

    work = bag_dir / '.reindex'
    shutil.rmtree(work, ignore_errors=True)  # left by an interrupted reindex
    work.mkdir()
    try:
        target = work / bag_dir.name  # rosbags names the file <directory name>.mcap
        writer = Writer(target, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        rebuild = _Rebuild(writer)
        try:
            truncated = tuple(p.name for p in sources if not rebuild.copy(p))
        except BaseException:
            writer.abort()
            raise
        if not rebuild.counts:
            writer.abort()
            raise ReindexError(
                f'bag {str(bag_dir)!r}: {", ".join(names)} hold no complete chunk (the '
                'recorder stopped before its first flush): nothing to recover')
        writer.close()
        new_file = target / f'{bag_dir.name}.mcap'
        with open(new_file, 'rb') as stream:
            os.fsync(stream.fileno())
        os.replace(new_file, bag_dir / new_file.name)
        for source in sources:
            if source.name != new_file.name:
                source.unlink()
        os.replace(target / 'metadata.yaml', bag_dir / 'metadata.yaml')
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return ReindexResult(bag_dir, True, names, dict(rebuild.counts), truncated)


def describe(result: ReindexResult) -> str:
    """
    Describe a reindex result in one line.

    :param result: what :func:`reindex` returned.
    :return: the text.
    """
    counts = ', '.join(f'{topic}: {count}' for topic, count in result.message_counts.items())
    if not result.rebuilt:
        return (f'{result.bag_dir}: complete (metadata.yaml, MCAP footer): left as it is; '
                f'{result.message_count} messages ({counts})')
    state = (f'{", ".join(result.truncated_files)} ended without a footer (recorder stopped '
             'before closing the bag)' if result.truncated_files else 'closed files rebuilt')
    return (f'{result.bag_dir}: rebuilt metadata.yaml and {result.bag_dir.name}.mcap from '
            f'{", ".join(result.source_files)}; {state}; recovered {result.message_count} '
            f'messages ({counts})')


def main(argv: Sequence[str] | None = None) -> int:
    """
    Rebuild bags that their recorder did not close.

    :param argv: command-line arguments without the program name.
    :return: process exit code (2 for a bag that cannot be rebuilt).
    """
    parser = argparse.ArgumentParser(prog='reindex', description=__doc__.split('\n\n')[0])
    parser.add_argument('bags', nargs='+', metavar='BAG_DIR', help='bag directories')
    parser.add_argument('--force', action='store_true',
                        help='rebuild complete bags too (default: leave them alone)')
    args = parser.parse_args(argv)
    status = EXIT_OK
    for bag in args.bags:
        try:
            print(describe(reindex(bag, force=args.force)))
        except (BagError, OSError) as error:
            print(f'reindex: {error}', file=sys.stderr)
            status = EXIT_BAD_INPUT
    return status


if __name__ == '__main__':
    sys.exit(main())
