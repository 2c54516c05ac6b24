"""Reference checks of argraph's MCAP files with the PyPI `mcap` package (a reader and a
writer no one here wrote). Used by tests/unit/bag; prints one line per file.

  mcap_check.py conformance MCAP=JSON ...   stream-read each MCAP (CRCs validated) and compare
                                            its records with the conformance JSON
  mcap_check.py dump MCAP ...               list every message (topic, times, size, crc32),
                                            validate all CRCs and the summary/indexes
  mcap_check.py write OUT COMPRESSION       write a reference file with the Python writer
"""
import dataclasses
import json
import struct
import sys
import zlib

from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.records import Chunk, MessageIndex


def value(v):
    if isinstance(v, bool):
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (bytes, bytearray, memoryview)):
        return [str(b) for b in bytes(v)]
    if isinstance(v, dict):
        return {str(k): str(x) for k, x in v.items()}
    return v


def as_json_record(r):
    fields = sorted((f.name, value(getattr(r, f.name))) for f in dataclasses.fields(r))
    return {"type": type(r).__name__, "fields": [list(x) for x in fields]}


def normalise(rec):
    return {"type": rec["type"], "fields": sorted([list(x) for x in rec["fields"]])}


def check_summary_crc(path):
    data = open(path, "rb").read()
    footer_at = len(data) - 8 - 29
    op, length, summary_start, summary_offset_start, crc = struct.unpack_from(
        "<BQQQI", data, footer_at)
    if op != 2 or length != 20:
        raise ValueError("no footer")
    if crc == 0:
        return
    # The CRC runs from the summary (or the end of DataEnd when there is none) through the
    # footer's summary_offset_start field; find the start by walking the records.
    start = summary_start
    if start == 0:
        pos = 8
        while pos < footer_at:
            o, n = struct.unpack_from("<BQ", data, pos)
            pos += 9 + n
            if o == 0x0F:
                break
        start = pos
    actual = zlib.crc32(data[start:footer_at + 9 + 16])
    if actual != crc:
        raise ValueError(f"summary crc mismatch: stored {crc}, computed {actual}")


def conformance(pairs):
    ok = True
    for pair in pairs:
        path, spec = pair.split("=", 1)
        try:
            with open(path, "rb") as f:
                got = [as_json_record(r) for r in StreamReader(f, validate_crcs=True).records
                       if not isinstance(r, (Chunk, MessageIndex))]
            check_summary_crc(path)
            want = [normalise(r) for r in json.load(open(spec))["records"]]
            got = [normalise(r) for r in got]
            if got != want:
                for i, (g, w) in enumerate(zip(got, want)):
                    if g != w:
                        raise ValueError(f"record {i}: got {g} want {w}")
                raise ValueError(f"got {len(got)} records, want {len(want)}")
            print("OK", path)
        except Exception as e:  # noqa: BLE001 - report every failure, keep going
            ok = False
            print("FAIL", path, type(e).__name__, e)
    return ok


def dump(paths):
    ok = True
    for path in paths:
        try:
            lines = []
            topics = {}
            with open(path, "rb") as f:
                for r in StreamReader(f, validate_crcs=True).records:
                    name = type(r).__name__
                    if name == "Channel":
                        topics[r.id] = r.topic
                    if name == "Message":
                        lines.append(f"M {topics[r.channel_id]} {r.log_time} {r.publish_time} "
                                     f"{r.sequence} {len(r.data)} {zlib.crc32(r.data)}")
                    if name == "Attachment":
                        lines.append(f"A {r.name} {len(r.data)} {zlib.crc32(r.data)}")
                    if name == "Metadata":
                        lines.append(f"D {r.name} {sorted(r.metadata.items())}")
            check_summary_crc(path)
            with open(path, "rb") as f:
                reader = make_reader(f, validate_crcs=True)
                summary = reader.get_summary()
                indexed = sum(1 for _ in reader.iter_messages(log_time_order=False))
            nmsg = sum(1 for x in lines if x.startswith("M "))
            if summary is not None and indexed != nmsg:
                raise ValueError(f"indexed reader found {indexed} messages, stream {nmsg}")
            print("FILE", path, "summary" if summary is not None else "nosummary")
            for x in lines:
                print(x)
        except Exception as e:  # noqa: BLE001
            ok = False
            print("FAIL", path, type(e).__name__, e)
    return ok


def write(out, compression):
    from mcap.writer import CompressionType, Writer
    kind = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
            "none": CompressionType.NONE}[compression]
    with open(out, "wb") as f:
        w = Writer(f, compression=kind, chunk_size=4096)
        w.start(profile="", library="python-mcap")
        sid = w.register_schema(name="test.Blob", encoding="flatbuffer", data=b"\x01\x02\x03")
        a = w.register_channel(topic="/a", message_encoding="flatbuffer", schema_id=sid,
                               metadata={"type": "test.Blob"})
        b = w.register_channel(topic="/b", message_encoding="flatbuffer", schema_id=sid)
        for i in range(200):
            data = bytes((i * 7 + k) % 256 for k in range(100 + i))
            w.add_message(channel_id=a if i % 3 else b, log_time=1000 + i * 10,
                          publish_time=500 + i * 10, sequence=i, data=data)
        w.add_attachment(create_time=1, log_time=2, name="calib.yaml",
                         media_type="text/yaml", data=b"fx: 500\n")
        w.add_metadata(name="run", data={"robot": "argraph", "take": "1"})
        w.finish()
    print("WROTE", out)
    return True


if __name__ == "__main__":
    mode = sys.argv[1]
    if mode == "conformance":
        sys.exit(0 if conformance(sys.argv[2:]) else 1)
    if mode == "dump":
        sys.exit(0 if dump(sys.argv[2:]) else 1)
    if mode == "write":
        sys.exit(0 if write(sys.argv[2], sys.argv[3]) else 1)
    sys.exit(2)
