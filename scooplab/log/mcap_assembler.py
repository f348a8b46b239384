"""Lays out a complete, indexed MCAP file: chunks (compressed), metadata, attachments, summary, footer.

`McapAssembler` knows nothing about trials: it takes schemas, channels and message `Stream`s
(`scooplab.log.mcap_messages`) and produces the file as a list of buffers, with every CRC, index and
statistic the spec defines. Small records go through the `mcap.records` classes; chunks are written
by hand so that megabytes are not copied through `RecordBuilder`.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable

import numpy as np
import zstandard
from mcap.data_stream import RecordBuilder
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from .mcap_format import (
    MAGIC,
    OP_ATTACHMENT_INDEX,
    OP_CHANNEL,
    OP_CHUNK,
    OP_CHUNK_INDEX,
    OP_FOOTER,
    OP_METADATA_INDEX,
    OP_SCHEMA,
    OP_STATISTICS,
    RECORD_PREFIX,
)
from .mcap_messages import ChunkPlan, Stream, chunk_payload, plan_chunks

Buffer = bytes | np.ndarray  # a part of the output file: bytes, or a uint8 array (uncompressed chunk)


def _compressor(compression: str, level: int) -> Callable[[np.ndarray], Buffer]:
    """chunk data -> compressed data; one zstd context per file, reused for all its chunks."""
    if compression == "zstd":
        return zstandard.ZstdCompressor(level=level).compress
    if compression == "lz4":
        import lz4.frame  # optional dependency: only needed if asked for

        return lambda data: lz4.frame.compress(data, compression_level=level)
    return lambda data: data


class McapAssembler:
    """Builds the file record by record, keeping offsets, the data section CRC and the summary.

    Layout: magic, Header, Schema and Channel records, Chunks each followed by its MessageIndex
    records, Metadata, Attachments, DataEnd (data section CRC), then the summary: Schemas,
    Channels, Statistics, ChunkIndexes, AttachmentIndexes, MetadataIndexes, SummaryOffsets,
    Footer (summary CRC) and magic. The output is a list of buffers (bytes, or uint8 arrays for
    uncompressed chunks) so that nothing is joined into one big buffer.
    """

    def __init__(self, library: str, profile: str = "") -> None:
        self.parts: list[Buffer] = []
        self.offset = 0
        self._crc = 0
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.stats = Statistics(
            attachment_count=0,
            channel_count=0,
            channel_message_counts={},
            chunk_count=0,
            message_count=0,
            message_end_time=0,
            message_start_time=0,
            metadata_count=0,
            schema_count=0,
        )
        self.chunk_indexes: list[ChunkIndex] = []
        self.attachment_indexes: list[AttachmentIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self._put(MAGIC)
        self._record(Header(profile=profile, library=library))

    def _put(self, data: Buffer) -> None:
        """Append a part, extending the data section CRC over it."""
        self.parts.append(data)
        self._crc = zlib.crc32(data, self._crc)
        self.offset += memoryview(data).nbytes

    def _record(self, record: McapRecord) -> int:
        """Serialise one record with its mcap.records class; returns its length in bytes."""
        builder = RecordBuilder()
        record.write(builder)
        data = builder.end()
        self._put(data)
        return len(data)

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self.schemas) + 1, data=data, encoding=encoding, name=name)
        self.schemas.append(schema)
        self._record(schema)
        return schema.id

    def add_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel = Channel(
            id=len(self.channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata=metadata,
            schema_id=schema_id,
        )
        self.channels.append(channel)
        self.stats.channel_message_counts[channel.id] = 0
        self._record(channel)
        return channel.id

    def add_streams(
        self, streams: list[Stream], compression: str = "zstd", level: int = 1, chunk_bytes: int = 1 << 20
    ) -> None:
        """Write all messages as time-sliced chunks of at most ~`chunk_bytes` uncompressed.

        Args:
            streams: one per channel, from `cdr_stream` / `variable_stream`.
            compression: "zstd", "lz4" or "" (none).
            level: compressor level (see `scooplab.log.mcap_io.encode_trial`).
            chunk_bytes: target maximum uncompressed chunk size in bytes.
        """
        compress = _compressor(compression, level)
        for plan in plan_chunks(streams, chunk_bytes):
            data, indexes = chunk_payload(plan)
            packed = compress(data)
            start = self.offset
            length = self._chunk(plan, zlib.crc32(data), len(data), compression, packed)
            index_offsets, index_start = {}, self.offset
            for channel_id, record in indexes:
                index_offsets[channel_id] = self.offset
                self._put(record)
            self.chunk_indexes.append(
                ChunkIndex(
                    chunk_length=length,
                    chunk_start_offset=start,
                    compression=compression,
                    compressed_size=len(packed),
                    message_end_time=plan.end_time,
                    message_index_length=self.offset - index_start,
                    message_index_offsets=index_offsets,
                    message_start_time=plan.start_time,
                    uncompressed_size=len(data),
                )
            )
            for s, first, stop in plan.parts:
                self.stats.channel_message_counts[s.channel_id] += stop - first
            self.stats.chunk_count += 1
        nonempty = [s for s in streams if s.ends.shape[0]]
        if nonempty:
            self.stats.message_count += sum(int(s.ends.shape[0]) for s in nonempty)
            self.stats.message_start_time = min(int(s.log_time[0]) for s in nonempty)
            self.stats.message_end_time = max(int(s.log_time[-1]) for s in nonempty)

    def _chunk(self, plan: ChunkPlan, crc: int, size: int, compression: str, packed: Buffer) -> int:
        """Write a Chunk record; returns its length in bytes.

        The fields are those of `mcap.records.Chunk.write`, but the prefix is packed here and the
        compressed data appended as its own part: going through RecordBuilder would copy
        megabytes twice for nothing.
        """
        name = compression.encode()
        n = len(packed) if isinstance(packed, bytes) else packed.nbytes
        body = 8 + 8 + 8 + 4 + 4 + len(name) + 8 + n
        head = struct.pack("<BQQQQII", OP_CHUNK, body, plan.start_time, plan.end_time, size, crc, len(name))
        self._put(head + name + struct.pack("<Q", n))
        self._put(packed)
        return RECORD_PREFIX + body

    def add_metadata(self, name: str, metadata: dict[str, str]) -> None:
        start = self.offset
        length = self._record(Metadata(name=name, metadata=metadata))
        self.metadata_indexes.append(MetadataIndex(offset=start, length=length, name=name))

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0) -> None:
        start = self.offset
        attachment = Attachment(create_time=log_time, log_time=log_time, name=name, media_type=media_type, data=data)
        length = self._record(attachment)
        self.attachment_indexes.append(
            AttachmentIndex(
                offset=start,
                length=length,
                log_time=log_time,
                create_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )

    def finish(self) -> list[Buffer]:
        """DataEnd, summary, footer and magic; returns all parts of the file in order."""
        self._record(DataEnd(self._crc))
        st = self.stats
        st.schema_count, st.channel_count = len(self.schemas), len(self.channels)
        st.attachment_count, st.metadata_count = len(self.attachment_indexes), len(self.metadata_indexes)
        summary_start = self.offset
        builder = RecordBuilder()
        offsets = []
        groups = [
            (OP_SCHEMA, self.schemas),
            (OP_CHANNEL, self.channels),
            (OP_STATISTICS, [st]),
            (OP_CHUNK_INDEX, self.chunk_indexes),
            (OP_ATTACHMENT_INDEX, self.attachment_indexes),
            (OP_METADATA_INDEX, self.metadata_indexes),
        ]
        for opcode, records in groups:
            if records:
                group_start = builder.count
                for r in records:
                    r.write(builder)
                offsets.append(SummaryOffset(opcode, summary_start + group_start, builder.count - group_start))
        summary_offset_start = summary_start + builder.count
        for o in offsets:
            o.write(builder)
        summary = builder.end()
        # The summary CRC covers the summary and the footer fields before the CRC itself.
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", OP_FOOTER, 20, summary_start, summary_offset_start), crc)
        self._put(summary)
        self._record(Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc))
        self._put(MAGIC)
        return self.parts
