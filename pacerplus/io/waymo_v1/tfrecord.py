"""TFRecord files without TensorFlow: read records one at a time (CRCs checked), write them.

A TFRecord file is a sequence of records, each::

    uint64 length            (little-endian)
    uint32 masked_crc32c(the 8 length bytes)
    byte   data[length]
    uint32 masked_crc32c(data)

with ``masked(crc) = ((crc >> 15) | (crc << 17)) + 0xa282ead8`` (mod 2**32). `iter_records` reads
a file record by record (never the whole file) and raises InputError naming the file and the byte
offset of the record at fault: a truncated record, a length or data CRC that does not match.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

import google_crc32c

from pacerplus.core.errors import InputError

MASK_DELTA = 0xA282EAD8
HEADER = 12  # uint64 length + uint32 CRC of it
FOOTER = 4  # uint32 CRC of the data
# A record longer than this is a damaged length field, not a frame (Waymo frames are ~1-10 MB).
MAX_RECORD_BYTES = 1 << 31


def masked_crc(data: bytes) -> int:
    """TFRecord's masked CRC32C of `data`."""
    crc = google_crc32c.value(data)
    return (((crc >> 15) | (crc << 17)) + MASK_DELTA) & 0xFFFFFFFF


def iter_records(path: str | Path, check_crc: bool = True) -> Iterator[tuple[int, bytes]]:
    """(byte offset, data) of every record of a TFRecord file, in order, one in memory at a time."""
    path = Path(path)
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise InputError(f"{path}: cannot open TFRecord file ({exc.strerror or exc})") from None
    with f:
        yield from _records(f, path, check_crc)


def _records(f: BinaryIO, path: Path, check_crc: bool) -> Iterator[tuple[int, bytes]]:
    offset = 0
    index = 0
    while True:
        header = f.read(HEADER)
        if not header:
            return
        where = f"{path}: record {index} at byte offset {offset}"
        if len(header) < HEADER:
            raise InputError(f"{where}: truncated record header ({len(header)} of {HEADER} bytes; "
                             f"the file ends inside it)")
        length_bytes = header[:8]
        (length,) = struct.unpack("<Q", length_bytes)
        (length_crc,) = struct.unpack("<I", header[8:])
        if check_crc and masked_crc(length_bytes) != length_crc:
            raise InputError(f"{where}: bad CRC of the record length (not a TFRecord file, or corrupt)")
        if length > MAX_RECORD_BYTES:
            raise InputError(f"{where}: record length {length} bytes is implausible (corrupt length field)")
        data = f.read(length)
        if len(data) < length:
            raise InputError(f"{where}: truncated record ({len(data)} of {length} data bytes; the file ends inside it)")
        footer = f.read(FOOTER)
        if len(footer) < FOOTER:
            raise InputError(f"{where}: truncated record (the data CRC is missing; the file ends inside it)")
        if check_crc and masked_crc(data) != struct.unpack("<I", footer)[0]:
            raise InputError(f"{where}: bad CRC of the record data ({length} bytes): the record is corrupt")
        yield offset, data
        offset += HEADER + length + FOOTER
        index += 1


def encode_record(data: bytes) -> bytes:
    """One record's bytes (header, data, footer)."""
    length = struct.pack("<Q", len(data))
    return length + struct.pack("<I", masked_crc(length)) + data + struct.pack("<I", masked_crc(data))


def write_records(path: str | Path, records: Iterable[bytes]) -> int:
    """Write records to a TFRecord file (replacing it); returns the number of bytes written."""
    n = 0
    with open(path, "wb") as f:
        for data in records:
            rec = encode_record(data)
            f.write(rec)
            n += len(rec)
    return n


def looks_like_tfrecord(path: str | Path) -> bool:
    """Whether a file starts with a record header whose length CRC matches."""
    try:
        with open(path, "rb") as f:
            header = f.read(HEADER)
    except OSError:
        return False
    return len(header) == HEADER and masked_crc(header[:8]) == struct.unpack("<I", header[8:])[0]
