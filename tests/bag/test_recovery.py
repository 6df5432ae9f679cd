"""Recovery of truncated, unindexed and corrupt ROS 1 bags (contact_viewer.bag.recovery)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import ConnectionExtRosbag1
from rosbags.rosbag1 import Reader, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from contact_viewer.bag.recovery import RecoveryReport, _FastWriter, recover_ros1
from contact_viewer.errors import BagError

AUDIO_MSG = "uint8[] data\n"
AUDIO_TYPE = "audio_common_msgs/msg/AudioData"
AUDIO_MD5 = "f43a8e1b362b75baa741461b46adc7e0"  # canonical, as in real recordings

Message = tuple[str, int, bytes]  # topic, time (ns), raw bytes


def _typestore() -> Typestore:
    ts = get_typestore(Stores.ROS1_NOETIC)
    ts.register(get_types_from_msg(AUDIO_MSG, AUDIO_TYPE))
    return ts


@dataclass(frozen=True)
class Layout:
    """Where the chunks of an intact bag lie (bytes) and when they start (ns)."""

    chunk_pos: list[int]  # start of each chunk record
    chunk_end: list[int]  # end of each chunk record's data
    chunk_start_time: list[int]
    index_pos: int


def _layout(path: Path) -> Layout:
    with Reader(path) as reader:
        infos = sorted(reader.chunk_infos, key=lambda c: c.pos)
        chunks = [reader.chunks[c.pos] for c in infos]
    head = path.read_bytes()[:4096]
    at = head.index(b"index_pos=") + len(b"index_pos=")
    return Layout(
        chunk_pos=[c.pos for c in infos],
        chunk_end=[c.datapos + c.datasize for c in chunks],
        chunk_start_time=[c.start_time for c in infos],
        index_pos=int.from_bytes(head[at : at + 8], "little"),
    )


def _write_bag(
    path: Path,
    compression: Writer.CompressionFormat | None = None,
    *,
    n: int = 120,
    backwards: bool = False,
) -> list[Message]:
    """An audio + image + wrench bag with ~30 small chunks and unique message times.

    With ``backwards``, the second half is recorded with times before the first half's.
    """
    ts = _typestore()
    rng = np.random.default_rng(7)
    written: list[Message] = []
    writer = Writer(path)
    if compression is not None:
        writer.set_compression(compression)
    writer.chunk_threshold = 2048  # bytes: ~35 chunks from 120 messages
    with writer:
        audio = writer.add_connection(
            "/audio", AUDIO_TYPE, msgdef=AUDIO_MSG, md5sum=AUDIO_MD5, callerid="/audio_capture"
        )
        image = writer.add_connection("/camera/image", "sensor_msgs/msg/Image", typestore=ts)
        wrench = writer.add_connection(
            "/ft", "geometry_msgs/msg/WrenchStamped", typestore=ts, latching=1
        )
        audio_cls = ts.types[AUDIO_TYPE]
        image_cls = ts.types["sensor_msgs/msg/Image"]
        header_cls = ts.types["std_msgs/msg/Header"]
        time_cls = ts.types["builtin_interfaces/msg/Time"]
        wrench_cls = ts.types["geometry_msgs/msg/WrenchStamped"]
        w_cls = ts.types["geometry_msgs/msg/Wrench"]
        v_cls = ts.types["geometry_msgs/msg/Vector3"]
        for i in range(n):
            t = 1_700_000_000_000_000_000 + i * 10_000_000 + 123  # 10 ms apart
            if backwards and i >= n // 2:
                t -= (n // 2) * 10_000_000 + 5_000_000  # before every time of the first half
            stamp = time_cls(sec=t // 10**9, nanosec=t % 10**9)
            header = header_cls(seq=i, stamp=stamp, frame_id="sensor")
            kind = i % 3
            if kind == 0:
                conn, typ = audio, AUDIO_TYPE
                msg: object = audio_cls(data=rng.integers(0, 256, 1024, dtype=np.uint8))
            elif kind == 1:
                conn, typ = image, "sensor_msgs/msg/Image"
                pixels = rng.integers(0, 256, 16 * 12 * 3, dtype=np.uint8)
                msg = image_cls(header, 12, 16, "rgb8", 0, 48, pixels)
            else:
                conn, typ = wrench, "geometry_msgs/msg/WrenchStamped"
                f, q = rng.normal(size=3), rng.normal(size=3)
                msg = wrench_cls(header, w_cls(v_cls(*f), v_cls(*q)))
            raw = ts.serialize_ros1(msg, typ)
            writer.write(conn, t, raw)
            written.append((conn.topic, t, bytes(raw)))
    return written


def _read(path: Path) -> list[Message]:
    """All messages of the bag at ``path``, sorted by time."""
    with AnyReader([path]) as reader:
        msgs = [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]
    return sorted(msgs, key=lambda m: m[1])


def _connections(path: Path) -> dict[str, tuple[str, str, str, object]]:
    """(type, md5sum, message definition, ROS 1 extras) of each topic of the bag."""
    with AnyReader([path]) as reader:
        return {c.topic: (c.msgtype, c.digest, c.msgdef.data, c.ext) for c in reader.connections}


def _cut(src: Path, dst: Path, size: int) -> Path:
    with src.open("rb") as f:
        dst.write_bytes(f.read(size))
    return dst


def _unindex(src: Path, dst: Path, cut: int) -> Path:
    """What a killed recorder leaves: a bag header with index_pos = 0 and no index records."""
    data = bytearray(src.read_bytes()[:cut])
    for field in (b"index_pos=", b"conn_count=", b"chunk_count="):
        at = data.index(field, 0, 4096) + len(field)
        width = 8 if field == b"index_pos=" else 4
        data[at : at + width] = bytes(width)
    dst.write_bytes(bytes(data))
    return dst


COMPRESSIONS = [
    pytest.param(None, id="none"),
    pytest.param(Writer.CompressionFormat.LZ4, id="lz4"),
]


@pytest.fixture(scope="module")
def intact(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, list[Message]]]:
    base = tmp_path_factory.mktemp("intact")
    bags: dict[str, tuple[Path, list[Message]]] = {}
    for name, comp in (("none", None), ("lz4", Writer.CompressionFormat.LZ4)):
        path = base / f"{name}.bag"
        bags[name] = (path, _write_bag(path, comp))
    return bags


def _bag(intact: dict[str, tuple[Path, list[Message]]], comp: object) -> tuple[Path, list[Message]]:
    return intact["none" if comp is None else "lz4"]


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_truncated_bag_recovers_complete_chunks(
    intact: dict[str, tuple[Path, list[Message]]], comp: object, tmp_path: Path
) -> None:
    src, written = _bag(intact, comp)
    layout = _layout(src)
    assert len(layout.chunk_pos) >= 20
    k = len(layout.chunk_pos) // 2
    cut = (layout.chunk_pos[k] + layout.chunk_end[k]) // 2  # inside chunk k
    damaged = _cut(src, tmp_path / "cut.bag", cut)
    with pytest.raises(AnyReaderError, match="damaged"), AnyReader([damaged]):
        pass

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    expected = [m for m in written if m[1] < layout.chunk_start_time[k]]
    got = _read(tmp_path / "recovered.bag")
    assert got == expected  # identical raw bytes and times
    assert 0 < len(got) < len(written)
    assert report == RecoveryReport(k, len(expected), cut - layout.chunk_pos[k], 3, "incomplete")
    assert "incomplete and skipped" in report.summary()


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_definitions_survive_byte_for_byte(
    intact: dict[str, tuple[Path, list[Message]]], comp: object, tmp_path: Path
) -> None:
    src, _ = _bag(intact, comp)
    layout = _layout(src)
    damaged = _cut(src, tmp_path / "cut.bag", layout.chunk_end[5] + 3)
    recover_ros1(damaged, tmp_path / "recovered.bag")

    recovered = _connections(tmp_path / "recovered.bag")
    assert recovered == _connections(src)
    assert recovered["/audio"][:3] == (AUDIO_TYPE, AUDIO_MD5, AUDIO_MSG)
    assert recovered["/audio"][3] == ConnectionExtRosbag1("/audio_capture", None)
    assert recovered["/ft"][3] == ConnectionExtRosbag1(None, 1)
    # The custom type decodes from the recovered definition alone.
    with AnyReader([tmp_path / "recovered.bag"]) as reader:
        audio = [c for c in reader.connections if c.topic == "/audio"]
        _, _, raw = next(reader.messages(connections=audio))
        decoded: Any = reader.deserialize(raw, AUDIO_TYPE)
        assert len(decoded.data) == 1024


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_cut_inside_the_index_recovers_everything(
    intact: dict[str, tuple[Path, list[Message]]], comp: object, tmp_path: Path
) -> None:
    src, written = _bag(intact, comp)
    layout = _layout(src)
    damaged = _cut(src, tmp_path / "cut.bag", layout.index_pos + 10)

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    assert _read(tmp_path / "recovered.bag") == sorted(written, key=lambda m: m[1])
    assert report.chunks_recovered == len(layout.chunk_pos)
    assert report.bytes_discarded == 10


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_unindexed_bag_recovers_all_messages(
    intact: dict[str, tuple[Path, list[Message]]], comp: object, tmp_path: Path
) -> None:
    src, written = _bag(intact, comp)
    layout = _layout(src)
    damaged = _unindex(src, tmp_path / "killed.bag", layout.index_pos)
    with pytest.raises(AnyReaderError, match="not indexed"), AnyReader([damaged]):
        pass

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    assert _read(tmp_path / "recovered.bag") == sorted(written, key=lambda m: m[1])
    assert report == RecoveryReport(len(layout.chunk_pos), len(written), 0, 3)
    assert report.summary() == (
        f"recovered {len(layout.chunk_pos)} complete chunks ({len(written)} messages); "
        "the index was rebuilt, nothing was lost"
    )


def test_unindexed_and_cut_mid_chunk(
    intact: dict[str, tuple[Path, list[Message]]], tmp_path: Path
) -> None:
    src, written = intact["lz4"]
    layout = _layout(src)
    cut = layout.chunk_end[-1] - 7  # the recorder died while writing the last chunk
    damaged = _unindex(src, tmp_path / "killed.bag", cut)

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    expected = [m for m in written if m[1] < layout.chunk_start_time[-1]]
    assert _read(tmp_path / "recovered.bag") == expected
    assert report.chunks_recovered == len(layout.chunk_pos) - 1
    assert report.bytes_discarded == cut - layout.chunk_pos[-1]


def test_times_going_backwards_across_chunks(tmp_path: Path) -> None:
    src = tmp_path / "back.bag"
    written = _write_bag(src, backwards=True)
    damaged = _unindex(src, tmp_path / "killed.bag", _layout(src).index_pos)

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    assert report.messages_recovered == len(written)
    # AnyReader returns them in time order, every one with its own time and bytes.
    assert _read(tmp_path / "recovered.bag") == sorted(written, key=lambda m: m[1])


@pytest.mark.parametrize("content", [b"", b"#ROSBAG V2.0\n", b"hello, not a bag\n" * 100])
def test_not_a_bag_raises_bag_error(content: bytes, tmp_path: Path) -> None:
    path = tmp_path / "junk.bag"
    path.write_bytes(content)
    out = tmp_path / "recovered.bag"
    with pytest.raises(BagError) as info:
        recover_ros1(path, out)
    assert info.value.path == path
    assert str(path) in str(info.value)
    assert not out.exists()


def test_missing_file_raises_bag_error(tmp_path: Path) -> None:
    with pytest.raises(BagError, match="cannot be read"):
        recover_ros1(tmp_path / "absent.bag", tmp_path / "recovered.bag")


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_cut_inside_first_chunk_raises_bag_error(
    intact: dict[str, tuple[Path, list[Message]]], comp: object, tmp_path: Path
) -> None:
    src, _ = _bag(intact, comp)
    layout = _layout(src)
    damaged = _cut(src, tmp_path / "cut.bag", layout.chunk_pos[0] + 100)
    out = tmp_path / "recovered.bag"
    with pytest.raises(BagError, match="no complete chunk could be recovered") as info:
        recover_ros1(damaged, out)
    assert str(damaged) in str(info.value)
    assert not out.exists()


def _corrupt(src: Path, dst: Path, at: int, junk: bytes) -> Path:
    data = bytearray(src.read_bytes())
    data[at : at + len(junk)] = junk
    dst.write_bytes(bytes(data))
    return dst


# Offsets into an lz4 frame: 0 is the frame magic, 7 the first block's size (after the
# 4-byte magic and the 3-byte frame descriptor rosbags' writer emits).
@pytest.mark.parametrize("offset", [0, 7], ids=["frame-magic", "block-size"])
def test_corrupt_lz4_chunk_keeps_chunks_before_it(
    intact: dict[str, tuple[Path, list[Message]]], offset: int, tmp_path: Path
) -> None:
    src, written = intact["lz4"]
    layout = _layout(src)
    k = len(layout.chunk_pos) // 2
    with Reader(src) as reader:
        datapos = reader.chunks[layout.chunk_pos[k]].datapos
    damaged = _corrupt(src, tmp_path / "bad.bag", datapos + offset, b"\xff" * 4)

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    expected = [m for m in written if m[1] < layout.chunk_start_time[k]]
    assert _read(tmp_path / "recovered.bag") == expected
    assert report.chunks_recovered == k
    assert report.bytes_discarded == src.stat().st_size - layout.chunk_pos[k]
    assert "lz4" in report.stop_reason
    assert "skipped: the lz4 chunk at byte" in report.summary()


def test_corrupt_bz2_chunk_keeps_chunks_before_it(tmp_path: Path) -> None:
    src = tmp_path / "bz2.bag"
    written = _write_bag(src, Writer.CompressionFormat.BZ2, n=30)
    layout = _layout(src)
    k = len(layout.chunk_pos) // 2
    with Reader(src) as reader:
        datapos = reader.chunks[layout.chunk_pos[k]].datapos
    damaged = _corrupt(src, tmp_path / "bad.bag", datapos, b"XXXX")

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    expected = [m for m in written if m[1] < layout.chunk_start_time[k]]
    assert _read(tmp_path / "recovered.bag") == expected
    assert report.chunks_recovered == k
    assert "bz2" in report.stop_reason


def test_refuses_to_overwrite(
    intact: dict[str, tuple[Path, list[Message]]], tmp_path: Path
) -> None:
    out = tmp_path / "recovered.bag"
    out.write_bytes(b"keep me")
    with pytest.raises(FileExistsError):
        recover_ros1(intact["none"][0], out)
    assert out.read_bytes() == b"keep me"


def test_summary_units() -> None:
    assert RecoveryReport(1, 3400, 1_234_567, 2, "incomplete").summary() == (
        "recovered 1 complete chunk (3,400 messages); 1.2 MB at the end was incomplete and skipped"
    )
    assert "512 bytes at the end" in RecoveryReport(12, 5, 512, 1, "incomplete").summary()
    assert "3.0 GB" in RecoveryReport(12, 5, 3_000_000_000, 1, "x").summary()


def _reorder_message_headers(src: Path, dst: Path, order: tuple[bytes, ...]) -> Path:
    """Copy of an uncompressed bag whose message headers list their fields in ``order``.

    The header keeps its length, so the chunk and its index stay valid.
    """
    data = bytearray(src.read_bytes())
    with Reader(src) as reader:
        chunks = list(reader.chunks.values())
    for chunk in chunks:
        pos, end = chunk.datapos, chunk.datapos + chunk.datasize
        while pos < end:
            hlen = int.from_bytes(data[pos : pos + 4], "little")
            fields: dict[bytes, bytes] = {}
            at = pos + 4
            while at < pos + 4 + hlen:
                size = int.from_bytes(data[at : at + 4], "little")
                name, _, _ = bytes(data[at + 4 : at + 4 + size]).partition(b"=")
                fields[name] = bytes(data[at : at + 4 + size])
                at += 4 + size
            if fields[b"op"].endswith(b"=\x02"):
                data[pos + 4 : at] = b"".join(fields[name] for name in order)
            dlen = int.from_bytes(data[at : at + 4], "little")
            pos = at + 4 + dlen
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize(
    "order",
    [
        pytest.param((b"conn", b"op", b"time"), id="ros-cpp-order"),  # fast path
        pytest.param((b"time", b"conn", b"op"), id="other-order"),  # generic parser
    ],
)
def test_message_header_field_orders(
    intact: dict[str, tuple[Path, list[Message]]], order: tuple[bytes, ...], tmp_path: Path
) -> None:
    src, written = intact["none"]
    reordered = _reorder_message_headers(src, tmp_path / "reordered.bag", order)
    assert _read(reordered) == sorted(written, key=lambda m: m[1])  # still a valid bag
    damaged = _unindex(reordered, tmp_path / "killed.bag", _layout(src).index_pos)

    report = recover_ros1(damaged, tmp_path / "recovered.bag")

    assert report.messages_recovered == len(written)
    assert _read(tmp_path / "recovered.bag") == sorted(written, key=lambda m: m[1])


@pytest.mark.parametrize("comp", COMPRESSIONS)
def test_fast_writer_writes_the_same_bytes_as_rosbags(
    comp: Writer.CompressionFormat | None, tmp_path: Path
) -> None:
    ts = _typestore()
    rng = np.random.default_rng(3)
    payloads = [
        bytes(rng.integers(0, 256, int(rng.integers(0, 3000)), dtype=np.uint8)) for _ in range(200)
    ]
    paths = []
    for cls in (Writer, _FastWriter):
        path = tmp_path / f"{cls.__name__}.bag"
        writer = cls(path)
        if comp is not None:
            writer.set_compression(comp)
        writer.chunk_threshold = 8192
        with writer:
            conns = [
                writer.add_connection("/audio", AUDIO_TYPE, msgdef=AUDIO_MSG, md5sum=AUDIO_MD5),
                writer.add_connection("/ft", "geometry_msgs/msg/WrenchStamped", typestore=ts),
            ]
            for i, raw in enumerate(payloads):
                # Times out of order and with nanoseconds at both ends of their range.
                t = 1_700_000_000 * 10**9 + (i * 7919 % 200) * 999_999_999 + (i % 2)
                writer.write(conns[i % 2], t, memoryview(raw))
        paths.append(path)
    assert paths[0].read_bytes() == paths[1].read_bytes()
