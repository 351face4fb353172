"""One MCAP file, written so that a crash loses at most the chunk in progress (no ROS import).

Layout (MCAP spec, profile ``ros2``): magic, Header, Metadata, then every Schema and Channel
outside chunks, then one zstd Chunk per :meth:`McapFile.flush` followed by its MessageIndex
records; on close DataEnd, the summary (schemas, channels, Statistics, MetadataIndex,
ChunkIndex, SummaryOffsets), Footer, magic.

Everything up to the last flush is complete on disk, so :func:`repair_file` can scan a file
cut short (SIGKILL, full disk), truncate the torn tail and append the summary in place; it
needs a few kB of free space, not a second copy.  Record encoding uses ``mcap.records``.
"""

from __future__ import annotations

import errno
import io
import os
import struct
import zlib
from dataclasses import dataclass, field

import zstandard
from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel, ChunkIndex, DataEnd, Footer, Header, MessageIndex, Metadata, MetadataIndex, Schema, Statistics,
    SummaryOffset,
)

MAGIC = b"\x89MCAP0\r\n"
_MESSAGE = struct.Struct("<BQHIQQ")  # opcode, record length, channel id, sequence, log time, publish time
_RECORD = struct.Struct("<BQ")


class McapError(RuntimeError):
    """A file that is not MCAP, or an MCAP file damaged before its last complete chunk."""


@dataclass
class _Summary:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunk_indexes: list[ChunkIndex] = field(default_factory=list)
    metadata_indexes: list[MetadataIndex] = field(default_factory=list)
    counts: dict[int, int] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int = 0

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    def statistics(self) -> Statistics:
        return Statistics(
            attachment_count=0, channel_count=len(self.channels), channel_message_counts=dict(self.counts),
            chunk_count=len(self.chunk_indexes), message_count=self.message_count,
            metadata_count=len(self.metadata_indexes), message_start_time=self.start_ns or 0,
            message_end_time=self.end_ns, schema_count=len(self.schemas))

    def write_tail(self, stream, offset: int) -> None:
        """DataEnd + summary + Footer + magic at ``offset`` (the end of the data section)."""
        head = RecordBuilder()
        DataEnd(0).write(head)
        data_end = head.end()
        summary_start = offset + len(data_end)
        b = RecordBuilder()
        groups: list[SummaryOffset] = []

        def group(opcode: Opcode, records) -> None:
            start = b.count
            for r in records:
                r.write(b)
            if b.count > start:
                groups.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                            group_length=b.count - start))

        group(Opcode.SCHEMA, self.schemas.values())
        group(Opcode.CHANNEL, self.channels.values())
        group(Opcode.STATISTICS, [self.statistics()])
        group(Opcode.METADATA_INDEX, self.metadata_indexes)
        group(Opcode.CHUNK_INDEX, self.chunk_indexes)
        offsets_start = summary_start + b.count
        for g in groups:
            g.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start), crc)
        f = RecordBuilder()
        Footer(summary_start=summary_start, summary_offset_start=offsets_start, summary_crc=crc).write(f)
        stream.seek(offset)
        stream.write(data_end + summary + f.end() + MAGIC)
        stream.truncate()
        stream.flush()


class McapFile:
    """Append-only MCAP writer; the caller decides when a chunk ends (:meth:`flush`)."""

    def __init__(self, path: str | os.PathLike, profile: str = "ros2", library: str = "clutch_damper_ros",
                 metadata: dict[str, dict[str, str]] | None = None, compression_level: int = 3):
        self.path = os.fspath(path)
        self._stream = open(self.path, "xb")
        self._summary = _Summary()
        self._compressor = zstandard.ZstdCompressor(level=compression_level)
        self._chunk = bytearray()
        self._chunk_index: dict[int, list[tuple[int, int]]] = {}  # channel -> (log time, offset) in the chunk
        self._chunk_start = 0
        self._chunk_end = 0
        self.closed = False
        b = RecordBuilder()
        Header(profile=profile, library=library).write(b)
        self._stream.write(MAGIC + b.end())
        self.good_offset = self._stream.tell()
        for name, data in (metadata or {}).items():
            self.add_metadata(name, data)

    @property
    def size(self) -> int:
        """Bytes on disk plus the chunk in progress (uncompressed)."""
        return self.good_offset + len(self._chunk)

    @property
    def message_count(self) -> int:
        """Messages on disk (complete chunks); the chunk in progress is not counted until flushed."""
        return self._summary.message_count

    @property
    def chunk_bytes(self) -> int:
        """Uncompressed bytes of the chunk in progress."""
        return len(self._chunk)

    @property
    def chunk_start_ns(self) -> int | None:
        """Earliest log time in the chunk in progress (None: empty)."""
        return self._chunk_start if self._chunk else None

    @property
    def tail_bytes_estimate(self) -> int:
        """An upper bound on what :meth:`close` appends: DataEnd, the summary (its chunk index
        grows with every chunk), Footer and magic."""
        s = self._summary
        channels = sum(len(c.topic) + 64 + sum(len(k) + len(v) + 8 for k, v in c.metadata.items())
                       for c in s.channels.values())
        schemas = sum(len(x.name) + len(x.data) + 32 for x in s.schemas.values())
        indexes = len(s.chunk_indexes) * (64 + 10 * max(len(s.channels), 1))
        return 4096 + channels + schemas + indexes + 32 * len(s.metadata_indexes) + 16 * len(s.channels)

    def _write(self, data: bytes) -> None:
        self._stream.write(data)

    def _write_record(self, data: bytes) -> None:
        """A record outside chunks: goes before the chunk in progress."""
        self._stream.seek(self.good_offset)
        self._stream.write(data)
        self.good_offset = self._stream.tell()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        b = RecordBuilder()
        Metadata(name=name, metadata=data).write(b)
        raw = b.end()
        offset = self.good_offset
        self._write_record(raw)
        self._summary.metadata_indexes.append(MetadataIndex(offset=offset, length=len(raw), name=name))

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._summary.schemas) + 1
        schema = Schema(id=schema_id, name=name, encoding=encoding, data=data)
        b = RecordBuilder()
        schema.write(b)
        self._write_record(b.end())
        self._summary.schemas[schema_id] = schema
        return schema_id

    def add_channel(self, topic: str, schema_id: int, message_encoding: str, metadata: dict[str, str]) -> int:
        channel_id = len(self._summary.channels) + 1
        channel = Channel(id=channel_id, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                          metadata=metadata)
        b = RecordBuilder()
        channel.write(b)
        self._write_record(b.end())
        self._summary.channels[channel_id] = channel
        self._summary.counts[channel_id] = 0
        return channel_id

    def add_message(self, channel_id: int, log_time_ns: int, data: bytes, publish_time_ns: int, sequence: int = 0) -> None:
        chunk = self._chunk
        if not chunk:
            self._chunk_start = log_time_ns
            self._chunk_end = log_time_ns
        index = self._chunk_index.get(channel_id)
        if index is None:
            index = self._chunk_index[channel_id] = []
        index.append((log_time_ns, len(chunk)))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, 22 + len(data), channel_id, sequence & 0xFFFFFFFF, log_time_ns,
                               publish_time_ns)
        chunk += data
        if log_time_ns < self._chunk_start:
            self._chunk_start = log_time_ns
        if log_time_ns > self._chunk_end:
            self._chunk_end = log_time_ns

    def flush(self) -> None:
        """End the chunk in progress and push it to the OS: from here on a crash cannot lose it.

        An OSError (full disk) leaves ``good_offset`` at the end of the last complete chunk.
        """
        if self._chunk:
            raw = bytes(self._chunk)
            compressed = self._compressor.compress(raw)
            offset = self.good_offset
            b = RecordBuilder()
            b.start_record(Opcode.CHUNK)
            b.write(struct.pack("<QQQI", self._chunk_start, self._chunk_end, len(raw), zlib.crc32(raw)))
            b.write_prefixed_string("zstd")
            b.write8(len(compressed))
            b.write(compressed)
            b.finish_record()
            chunk_record = b.end()
            offsets = {}
            at = offset + len(chunk_record)
            for channel_id, records in self._chunk_index.items():
                offsets[channel_id] = at + b.count  # where each index record starts
                MessageIndex(channel_id=channel_id, records=records).write(b)
            indexes = b.end()
            self._stream.seek(offset)
            self._write(chunk_record + indexes)
            self._stream.flush()
            self._summary.chunk_indexes.append(ChunkIndex(
                message_start_time=self._chunk_start, message_end_time=self._chunk_end, chunk_start_offset=offset,
                chunk_length=len(chunk_record), message_index_offsets=offsets, message_index_length=len(indexes),
                compression="zstd", compressed_size=len(compressed), uncompressed_size=len(raw)))
            s = self._summary
            s.start_ns = self._chunk_start if s.start_ns is None else min(s.start_ns, self._chunk_start)
            s.end_ns = max(s.end_ns, self._chunk_end)
            for channel_id, records in self._chunk_index.items():
                s.counts[channel_id] += len(records)
            self._chunk = bytearray()
            self._chunk_index = {}
        else:
            self._stream.flush()
        self.good_offset = self._stream.tell()

    def close(self) -> None:
        """Last chunk, summary, footer.  Safe to call twice."""
        if self.closed:
            return
        try:
            self.flush()
            self._summary.write_tail(self._stream, self.good_offset)
        finally:
            self.closed = True
            self._stream.close()

    def abandon(self) -> bool:
        """After a write error: drop the torn tail, try to make the file whole where it stands
        (True if it is: readable without a repair)."""
        if self.closed:
            return True
        self.closed = True
        self._chunk = bytearray()
        whole = True
        try:
            self._stream.seek(self.good_offset)
            self._stream.truncate()
            self._summary.write_tail(self._stream, self.good_offset)
            self._stream.flush()
        except OSError:
            whole = False
            try:  # no room even for the summary: leave the complete chunks for `bag repair`
                self._stream.truncate(self.good_offset)
            except OSError:
                pass
        finally:
            try:
                self._stream.close()
            except OSError:
                whole = False
        return whole

    @property
    def summary(self) -> _Summary:
        return self._summary


# --- reading a file that may be cut short -----------------------------------------------------
@dataclass
class ScanResult:
    summary: _Summary
    data_end: int  # offset just past the last complete chunk group (where the summary goes)
    complete: bool  # a Footer was found: the file was closed properly
    torn_bytes: int  # bytes after data_end that were not part of a complete chunk group
    # message indexes of the last chunk, when they were torn: repair writes them anew
    missing_indexes: dict[int, list[tuple[int, int]]] = field(default_factory=dict)


def _records(buf: memoryview, start: int):
    at = start
    n = len(buf)
    while at + 9 <= n:
        opcode, length = _RECORD.unpack_from(buf, at)
        end = at + 9 + length
        if end > n:
            return
        yield opcode, at, end
        at = end


def scan_file(path: str | os.PathLike) -> ScanResult:
    """Rebuild the summary of an MCAP file from its data section, stopping at the first torn record."""
    with open(path, "rb") as f:
        data = f.read()
    if not data.startswith(MAGIC):
        raise McapError(f"{os.fspath(path)}: not an MCAP file (bad magic)")
    buf = memoryview(data)
    summary = _Summary()
    good = len(MAGIC)
    complete = False
    pending: ChunkIndex | None = None
    chunk_counts: dict[int, int] = {}
    chunk_records: dict[int, list[tuple[int, int]]] = {}
    chunk_times: tuple[int, int] = (0, 0)

    def commit(at: int) -> None:
        nonlocal pending, good
        if pending is not None:
            summary.chunk_indexes.append(pending)
            for cid, n in chunk_counts.items():
                summary.counts[cid] = summary.counts.get(cid, 0) + n
            summary.start_ns = chunk_times[0] if summary.start_ns is None else min(summary.start_ns, chunk_times[0])
            summary.end_ns = max(summary.end_ns, chunk_times[1])
            pending = None
        good = at

    for opcode, at, end in _records(buf, len(MAGIC)):
        body = ReadDataStream(io.BytesIO(buf[at + 9:end]))
        if opcode == Opcode.MESSAGE_INDEX and pending is not None:
            index = MessageIndex.read(body)
            pending.message_index_offsets[index.channel_id] = at
            pending.message_index_length = end - (pending.chunk_start_offset + pending.chunk_length)
            continue
        commit(at)
        if opcode in (Opcode.HEADER, Opcode.SCHEMA, Opcode.CHANNEL, Opcode.METADATA):
            if opcode == Opcode.SCHEMA:
                s = Schema.read(body)
                summary.schemas[s.id] = s
            elif opcode == Opcode.CHANNEL:
                c = Channel.read(body)
                summary.channels[c.id] = c
                summary.counts.setdefault(c.id, 0)
            elif opcode == Opcode.METADATA:
                m = Metadata.read(body)
                summary.metadata_indexes.append(MetadataIndex(offset=at, length=end - at, name=m.name))
            good = end
        elif opcode == Opcode.CHUNK:
            start_t, end_t, usize, crc = struct.unpack_from("<QQQI", buf, at + 9)
            clen = struct.unpack_from("<I", buf, at + 9 + 28)[0]
            compression = bytes(buf[at + 9 + 32:at + 9 + 32 + clen]).decode()
            dlen = struct.unpack_from("<Q", buf, at + 9 + 32 + clen)[0]
            payload = buf[at + 9 + 32 + clen + 8:at + 9 + 32 + clen + 8 + dlen]
            raw = zstandard.ZstdDecompressor().decompress(payload, max_output_size=usize) if compression == "zstd" \
                else bytes(payload)
            if len(raw) != usize or (crc and zlib.crc32(raw) != crc):
                break  # damaged chunk: everything from here is the torn tail
            chunk_counts = {}
            chunk_records = {}
            for op, a, e in _records(memoryview(raw), 0):
                if op == Opcode.MESSAGE:
                    cid, _, log_time = struct.unpack_from("<HIQ", raw, a + 9)
                    chunk_counts[cid] = chunk_counts.get(cid, 0) + 1
                    chunk_records.setdefault(cid, []).append((log_time, a))
            chunk_times = (start_t, end_t)
            pending = ChunkIndex(message_start_time=start_t, message_end_time=end_t, chunk_start_offset=at,
                                 chunk_length=end - at, message_index_offsets={}, message_index_length=0,
                                 compression=compression, compressed_size=dlen, uncompressed_size=usize)
            good = end
        elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
            complete = opcode == Opcode.FOOTER or complete
            if opcode == Opcode.DATA_END:
                good = at
                # a summary follows: the file was closed; check for the footer at the very end
                complete = data.endswith(MAGIC) and len(data) >= len(MAGIC) * 2 + 29 and \
                    data[-len(MAGIC) - 29] == Opcode.FOOTER
                break
        else:
            good = end
    missing: dict[int, list[tuple[int, int]]] = {}
    if pending is not None:
        # the chunk is complete; its message indexes may be torn (then repair writes them anew)
        if set(pending.message_index_offsets) != set(chunk_counts):
            pending.message_index_offsets = {}
            pending.message_index_length = 0
            missing = chunk_records
        commit(pending.chunk_start_offset + pending.chunk_length + pending.message_index_length)
    return ScanResult(summary, good, complete, len(data) - good, missing)


def repair_file(path: str | os.PathLike) -> ScanResult:
    """Make a cut-short MCAP file whole in place: truncate the torn tail, append the summary."""
    result = scan_file(path)
    if result.complete:
        return result
    end = good_end = result.data_end
    with open(path, "r+b", buffering=0) as raw:  # unbuffered: a full disk is met here, where it can be undone
        raw.truncate(end)
        f = _WriteAll(raw)
        try:
            _append_tail(f, result, end)
        except OSError:
            f.truncate(good_end)  # no room: the complete chunks as they were, for a repair with room
            raise
    return result


class _WriteAll:
    """An unbuffered file whose ``write`` writes everything or raises (a raw write may write
    part and return the count: the disk full)."""

    def __init__(self, raw):
        self.raw = raw

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = self.raw.write(view)
            if not n:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            view = view[n:]
        return len(data)

    def seek(self, *args) -> int:
        return self.raw.seek(*args)

    def tell(self) -> int:
        return self.raw.tell()

    def truncate(self, *args) -> int:
        return self.raw.truncate(*args)

    def flush(self) -> None:
        pass  # nothing is held back


def _append_tail(f, result: ScanResult, end: int) -> None:
    """The message indexes a torn last chunk lacks, then the summary, from ``end`` on."""
    if result.missing_indexes:
        last = result.summary.chunk_indexes[-1]
        b = RecordBuilder()
        for channel_id, records in result.missing_indexes.items():
            last.message_index_offsets[channel_id] = end + b.count
            MessageIndex(channel_id=channel_id, records=records).write(b)
        indexes = b.end()
        last.message_index_length = len(indexes)
        f.seek(end)
        f.write(indexes)
        end += len(indexes)
    result.summary.write_tail(f, end)
