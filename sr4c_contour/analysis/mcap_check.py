"""
Check an MCAP file before it is read: its footer, and the CRC of every chunk.

A recorder writes a bag's MCAP file chunk by chunk; each chunk record carries the CRC-32 of its
uncompressed records (error_logger writes it: :mod:`sr4c_contour.ros.bag_writer`). A file whose
bytes changed after it was written (a bad disk, a copy gone wrong) reads back with other values
and nothing else to tell: eight bytes of one recorded joint position were enough to turn a
contour maximum of 180.56 um into 282 um of a bag "complete" in every other respect.
:func:`check_chunks` streams the file record by record (``mcap``'s stream reader, chunks
undecoded), recomputes every chunk's CRC and reports the chunks that fail, those that carry no
CRC (bags of other recorders, or of this one before it wrote them) and whether the file ends
with its footer (a file without one was cut short: its recorder was killed, or a copy stopped).
Plain file reading: no ROS.
"""

from dataclasses import dataclass
import pathlib
import struct
from typing import Iterator, Optional
import zlib

from mcap.exceptions import McapError
from mcap.records import Chunk, Footer
from mcap.stream_reader import get_chunk_data_stream, StreamReader

MCAP_MAGIC = b'\x89MCAP0\r\n'
FOOTER_LENGTH = 1 + 8 + 8 + 8 + 4  # opcode, record length, summary start, offset start, crc


@dataclass(frozen=True)
class DamagedChunk:
    """A chunk whose records do not match its CRC."""

    index: int
    """1-based position of the chunk in the file."""
    start_ns: int
    """Bag time of its first message, ns."""
    end_ns: int
    """Bag time of its last message, ns."""


@dataclass(frozen=True)
class ChunkCheck:
    """What :func:`check_chunks` found in one MCAP file."""

    path: pathlib.Path
    chunks: int
    """Complete chunk records read."""
    without_crc: int
    """Chunks whose CRC field is 0 (not computed by their writer: not checkable)."""
    damaged: tuple[DamagedChunk, ...]
    """Chunks whose CRC does not match their records."""
    footer: bool
    """Whether the file ends with its footer (closed by its writer)."""
    stopped: Optional[str] = None
    """Why reading stopped before the footer (an incomplete or unreadable record), if it did."""

    @property
    def intact(self) -> bool:
        """Tell whether no chunk failed its CRC and the file was read to its footer."""
        return not self.damaged and self.footer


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


def chunk_data(chunk: Chunk) -> bytes:
    """
    Return the uncompressed records of a chunk.

    :param chunk: a chunk record.
    :return: its records as bytes (what the CRC is computed over).
    """
    stream, length = get_chunk_data_stream(chunk, validate_crc=False)
    return stream.read(length)


def chunk_is_damaged(chunk: Chunk) -> bool:
    """
    Tell whether a chunk's records fail its CRC (a chunk without a CRC is not damaged).

    :param chunk: a chunk record.
    :return: True when the CRC is set and does not match.
    """
    return chunk.uncompressed_crc != 0 and zlib.crc32(chunk_data(chunk)) != chunk.uncompressed_crc


def stream_records(path: pathlib.Path) -> Iterator[object]:
    """
    Yield the records of an MCAP file, chunks undecoded, up to the first incomplete one.

    :param path: the file.
    :return: an iterator of mcap records; it ends at the footer or at a record it cannot read
        (then the last item is a ``str``: why).
    """
    with open(path, 'rb') as stream:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
        try:
            yield from reader.records
        # struct.error: a record cut inside a fixed-size field (the mcap reader unpacks it
        # from the bytes that are there), as a file size limit cuts a message index
        except (McapError, ValueError, EOFError, UnicodeDecodeError, MemoryError,
                struct.error) as error:
            yield f'{type(error).__name__}: {error}' if str(error) else type(error).__name__


def check_chunks(path: pathlib.Path) -> ChunkCheck:
    """
    Recompute the CRC of every chunk of an MCAP file.

    :param path: the file.
    :return: what was found.
    """
    chunks = without_crc = 0
    damaged = []
    footer = False
    stopped = None
    for record in stream_records(path):
        if isinstance(record, str):
            stopped = record
        elif isinstance(record, Chunk):
            chunks += 1
            if record.uncompressed_crc == 0:
                without_crc += 1
            elif chunk_is_damaged(record):
                damaged.append(DamagedChunk(chunks, record.message_start_time,
                                            record.message_end_time))
        elif isinstance(record, Footer):
            footer = True
    return ChunkCheck(path, chunks, without_crc, tuple(damaged), footer, stopped)


def describe_damage(check: ChunkCheck) -> str:
    """
    Say which chunks of a file failed their CRC, for an error message.

    :param check: the result of :func:`check_chunks` (with damaged chunks).
    :return: e.g. ``chunk 7 of 20 (bag time 3.2 to 3.9 s) fails its CRC``.
    """
    parts = [f'chunk {c.index} (bag time {c.start_ns * 1e-9:.3f} to {c.end_ns * 1e-9:.3f} s)'
             for c in check.damaged[:3]]
    more = f' and {len(check.damaged) - 3} more' if len(check.damaged) > 3 else ''
    verb = 'fails its' if len(check.damaged) == 1 else 'fail their'
    return (f'{", ".join(parts)}{more} of the {check.chunks} chunks of {check.path.name} {verb} '
            'CRC check')
