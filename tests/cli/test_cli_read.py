"""The real ``contact-viewer`` command in a subprocess: info, bad input, several bags."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag1 import Reader, Writer

from contact_viewer.bag.msgdefs import AUDIO_DATA, AUDIO_INFO, AUDIO_MSGDEFS, typestore_with_audio
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

CLI = str(Path(sys.executable).with_name("contact-viewer"))
SMALL: dict[str, Any] = {"width": 160, "height": 120}
INFO_KEYS = {"duration_s", "topics", "roles", "audio", "images", "wrench", "label", "warnings"}


def _run(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([CLI, *map(str, args)], capture_output=True, text=True, timeout=180)


def _info_json(*args: str | Path) -> tuple[subprocess.CompletedProcess[str], Any]:
    proc = _run("info", "--json", *args)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc, json.loads(proc.stdout) if proc.stdout.strip() else None


def _one_error_line(proc: subprocess.CompletedProcess[str], path: Path, problem: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("contact-viewer: error: ")
    assert str(path) in lines[0] and problem in lines[0], lines[0]


def _check_summary(summary: dict[str, Any], truth: BagTruth) -> None:
    assert set(summary) >= INFO_KEYS
    assert summary["duration_s"] == pytest.approx((truth.end_ns - truth.start_ns) / 1e9, abs=1e-6)
    topics = {t["topic"]: t for t in summary["topics"]}
    assert {k: t["type"] for k, t in topics.items()} == truth.topics
    assert topics["/audio"]["count"] == truth.n_audio_messages
    image_topic = truth.image_topic
    assert image_topic is not None
    assert summary["roles"] == {"audio": "/audio",
                                "audio_info": "/audio_info" if truth.spec.audio_info else None,
                                "image": image_topic, "cameras": [image_topic],
                                "wrench": "/ft_sensor", "recorder": "audio_common"}
    audio = summary["audio"]
    assert (audio["sample_rate"], audio["channels"], audio["format"], audio["samples"]) == (
        truth.sample_rate, truth.channels, truth.audio_format, truth.n_audio_samples)
    assert audio["duration_s"] == pytest.approx(truth.n_audio_samples / truth.sample_rate,
                                                abs=1e-6)
    assert summary["images"]["count"] == truth.image_times_ns.size
    assert summary["images"]["rate_hz"] == pytest.approx(truth.spec.fps, rel=1e-3)
    assert summary["wrench"]["count"] == truth.n_wrench
    assert summary["wrench"]["rate_hz"] == pytest.approx(truth.spec.wrench_rate, rel=1e-3)
    assert summary["label"] == truth.label


@pytest.mark.parametrize("fixture", ["ros1_bag", "mcap_bag"])
def test_info_json_matches_the_truth(fixture: str, request: pytest.FixtureRequest) -> None:
    truth: BagTruth = request.getfixturevalue(fixture)
    proc, summary = _info_json(truth.path)
    assert proc.returncode == 0, proc.stderr
    _check_summary(summary, truth)
    assert summary["warnings"] == []


def test_upper_case_bag_named_and_in_a_folder(ros1_bag: BagTruth, tmp_path: Path) -> None:
    """RUN.BAG is the same bag named or found in a folder, for info and segment alike."""
    folder = tmp_path / "stick"
    folder.mkdir()
    upper = folder / "RUN_LEAF1.BAG"
    shutil.copy(ros1_bag.path, upper)
    proc, summary = _info_json(upper)
    assert proc.returncode == 0, proc.stderr
    _check_summary(summary, ros1_bag)
    proc, summaries = _info_json(folder)  # a folder: a list, even of one bag
    assert proc.returncode == 0, proc.stderr
    assert [s["path"] for s in summaries] == [str(upper)]
    _check_summary(summaries[0], ros1_bag)
    proc = _run("segment", "--json", "--no-write", folder)
    assert proc.returncode == 0, proc.stderr
    docs = json.loads(proc.stdout)
    assert isinstance(docs, list) and [d["bag"] for d in docs] == [str(upper)]
    contacts = [(s["start_s"], s["end_s"]) for s in docs[0]["segments"] if s["contact"]]
    assert len(contacts) == len(ros1_bag.contacts_s)
    for (start, end), (t_start, t_end) in zip(contacts, ros1_bag.contacts_s, strict=True):
        assert abs(start - t_start) < 0.1 and abs(end - t_end) < 0.1


def test_info_text_mentions_the_roles(ros1_bag: BagTruth) -> None:
    proc = _run("info", ros1_bag.path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    assert "roles:" in out
    for role, topic in (("audio", "/audio"), ("audio_info", "/audio_info"),
                        ("image", ros1_bag.image_topic), ("wrench", "/ft_sensor")):
        assert any(line.split()[:2] == [role, topic] for line in out.splitlines()), role
    assert f"{ros1_bag.sample_rate} Hz" in out and "S16LE" in out
    assert f"{ros1_bag.image_times_ns.size} frames" in out


# --- damaged and unusable bags --------------------------------------------------------------

def _copy_without(src: Path, dst: Path, drop: set[str]) -> Path:
    """Copy a ROS 1 bag's messages, byte for byte, leaving out the topics in ``drop``."""
    with AnyReader([src]) as reader, Writer(dst) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             md5sum=c.digest)
                 for c in reader.connections if c.topic not in drop}
        for conn, t_ns, raw in reader.messages():
            if conn.id in conns:
                writer.write(conns[conn.id], t_ns, raw)
    return dst


def _unindexed(src: Path, dst: Path) -> Path:
    """What a killed recorder leaves: index_pos = 0 and no index records."""
    data = bytearray(src.read_bytes())
    at = data.index(b"index_pos=", 0, 4096) + len(b"index_pos=")
    data = data[: int.from_bytes(data[at : at + 8], "little")]
    for field, width in ((b"index_pos=", 8), (b"conn_count=", 4), (b"chunk_count=", 4)):
        at = data.index(field, 0, 4096) + len(field)
        data[at : at + width] = bytes(width)
    dst.write_bytes(bytes(data))
    return dst


@pytest.fixture(scope="module")
def bad(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A good bag and one of each kind of bad input, written once for the module."""
    d = tmp_path_factory.mktemp("bad")
    good = write_bag(d / "good_leaf1.bag", BagSpec(duration_s=3.0, contacts=((1.0, 2.0),),
                                                   **SMALL))
    lz4 = write_bag(d / "lz4src_leaf1.bag", BagSpec(duration_s=3.0, contacts=((1.0, 2.0),),
                                                    compression="lz4", **SMALL))
    store = typestore_with_audio(1)
    paths: dict[str, Any] = {"good": good, "lz4": lz4, "missing": d / "missing_leaf1.bag"}

    (d / "x.bag").write_text("this is not a bag\n")
    paths["text"] = d / "x.bag"
    (d / "empty.bag").write_bytes(b"")
    paths["empty"] = d / "empty.bag"

    raw = good.path.read_bytes()
    paths["truncated"] = d / "truncated_leaf1.bag"
    paths["truncated"].write_bytes(raw[: len(raw) * 2 // 3])
    paths["unindexed"] = _unindexed(good.path, d / "unindexed_leaf1.bag")

    paths["badmd5"] = d / "badmd5_leaf1.bag"
    with Writer(paths["badmd5"]) as writer:
        conn = writer.add_connection("/audio", AUDIO_DATA, msgdef=AUDIO_MSGDEFS[AUDIO_DATA],
                                     md5sum="0123456789abcdef0123456789abcdef")
        msg = store.types[AUDIO_DATA](data=np.zeros(64, np.uint8))
        writer.write(conn, 10**9, store.serialize_ros1(msg, AUDIO_DATA))

    paths["noaudio"] = _copy_without(good.path, d / "noaudio_leaf1.bag",
                                     {"/audio", "/audio_info"})

    paths["nomsgs"] = d / "nomsgs_leaf1.bag"
    with Writer(paths["nomsgs"]) as writer:
        writer.add_connection("/audio", AUDIO_DATA, typestore=store)

    paths["mp3"] = d / "mp3_leaf1.bag"
    with Writer(paths["mp3"]) as writer:
        info = writer.add_connection("/audio_info", AUDIO_INFO, typestore=store)
        audio = writer.add_connection("/audio", AUDIO_DATA, typestore=store)
        writer.write(info, 10**9, store.serialize_ros1(store.types[AUDIO_INFO](
            channels=1, sample_rate=16000, sample_format="S16LE", bitrate=128000,
            coding_format="mp3"), AUDIO_INFO))
        for k in range(3):
            msg = store.types[AUDIO_DATA](data=np.full(400, 0xFF, np.uint8))
            writer.write(audio, 10**9 + 1 + k * 25_000_000, store.serialize_ros1(msg, AUDIO_DATA))

    with Reader(lz4.path) as reader:
        infos = sorted(reader.chunk_infos, key=lambda c: c.pos)
        datapos = reader.chunks[infos[len(infos) // 2].pos].datapos
    damaged = bytearray(lz4.path.read_bytes())
    damaged[datapos : datapos + 4] = b"\xff" * 4
    paths["badlz4"] = d / "badlz4_leaf1.bag"
    paths["badlz4"].write_bytes(bytes(damaged))
    return paths


@pytest.mark.parametrize(
    ("name", "problem"),
    [
        ("missing", "no such file"),
        ("text", "not a bag"),
        ("empty", "file is empty"),
        ("badmd5", "message definition in the bag is broken"),
        ("nomsgs", "no messages"),
        ("mp3", "'mp3'"),
    ],
)
def test_unusable_input_is_one_line_and_exit_2(name: str, problem: str,
                                               bad: dict[str, Any]) -> None:
    path = bad[name]
    proc, out = _info_json(path)
    _one_error_line(proc, path, problem)
    assert out is None  # nothing on stdout for a bag that failed


@pytest.mark.parametrize(("name", "problem"), [("truncated", "bag is damaged"),
                                               ("badlz4", "damaged chunk")])
def test_damaged_bag_shows_what_was_recovered(name: str, problem: str,
                                              bad: dict[str, Any]) -> None:
    source: BagTruth = bad["good" if name == "truncated" else "lz4"]
    proc, summary = _info_json(bad[name])
    assert proc.returncode == 0, proc.stderr
    assert any(str(bad[name]) in w and problem in w for w in summary["warnings"])
    assert 0 < summary["images"]["count"] < source.image_times_ns.size
    assert 0 < summary["audio"]["samples"] < source.n_audio_samples

    # Without --json the warning is one line on stderr (segment prints warnings there).
    proc = _run("segment", bad[name])
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if problem in line]
    assert len(warnings) == 1 and str(bad[name]) in warnings[0]


def test_unindexed_bag_is_recovered_completely(bad: dict[str, Any]) -> None:
    proc, summary = _info_json(bad["unindexed"])
    assert proc.returncode == 0, proc.stderr
    good: BagTruth = bad["good"]
    assert summary["images"]["count"] == good.image_times_ns.size
    assert summary["audio"]["samples"] == good.n_audio_samples
    assert any("not indexed" in w and str(bad["unindexed"]) in w for w in summary["warnings"])


def test_bag_without_audio_shows_the_other_streams(bad: dict[str, Any]) -> None:
    good: BagTruth = bad["good"]
    proc, summary = _info_json(bad["noaudio"])
    assert proc.returncode == 0, proc.stderr
    assert summary["audio"] is None and summary["roles"]["audio"] is None
    assert summary["images"]["count"] == good.image_times_ns.size
    assert summary["wrench"]["count"] == good.n_wrench
    assert any("no audio topic" in w and str(bad["noaudio"]) in w for w in summary["warnings"])

    proc = _run("segment", "--json", bad["noaudio"])
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["segments"] == [] and any("no audio topic" in w for w in doc["warnings"])


def test_debug_shows_the_traceback(bad: dict[str, Any]) -> None:
    proc = _run("info", "--debug", bad["text"])
    assert proc.returncode == 2
    assert "Traceback" in proc.stderr and "not a bag" in proc.stderr


def test_several_bags_good_ones_still_processed(bad: dict[str, Any]) -> None:
    good: BagTruth = bad["good"]
    bags = [bad["text"], bad["missing"], good.path, bad["badmd5"], bad["empty"]]
    proc, summaries = _info_json(*bags)
    assert proc.returncode == 2
    assert [s["path"] for s in summaries] == [str(good.path)]
    _check_summary(summaries[0], good)
    errors = proc.stderr.strip().splitlines()
    assert len(errors) == 4
    for path, line in zip([b for b in bags if b != good.path], errors, strict=True):
        assert line.startswith("contact-viewer: error: ") and str(path) in line


def test_several_bags_segment_json(bad: dict[str, Any], tmp_path: Path) -> None:
    good = shutil.copy(bad["good"].path, tmp_path / "good_leaf1.bag")
    proc = _run("segment", "--json", bad["text"], good, bad["nomsgs"])
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    docs = json.loads(proc.stdout)
    ok = [d for d in docs if d.get("status") != "error"]
    assert [d["bag"] for d in ok] == [str(good)]
    assert any(s["contact"] for s in ok[0]["segments"])
    stderr = proc.stderr
    assert str(bad["text"]) in stderr and str(bad["nomsgs"]) in stderr


def test_view_bad_and_good_saves_the_good_recording(bad: dict[str, Any],
                                                    tmp_path: Path) -> None:
    good = shutil.copy(bad["good"].path, tmp_path / "good_leaf1.bag")
    out = tmp_path / "out"
    proc = _run(bad["text"], good, "--save", out)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    errors = [line for line in proc.stderr.splitlines() if "error" in line]
    assert len(errors) == 1 and str(bad["text"]) in errors[0]
    saved = sorted(out.glob("*.rrd"))
    assert [p.stem for p in saved] == ["good_leaf1"]
    assert saved[0].stat().st_size > 0


@pytest.mark.parametrize(("flag", "value"), [("--audio-rate", "0"), ("--audio-channels", "0")])
def test_a_zero_fallback_format_is_refused_not_ignored(ros1_bag: BagTruth, flag: str,
                                                       value: str) -> None:
    # It used to be read as "not given" (``args.audio_rate or config``) and silently ignored.
    proc = _run("info", ros1_bag.path, flag, value)
    assert proc.returncode == 2, proc.stderr
    name = flag.removeprefix("--").replace("-", "_")
    assert proc.stderr.count("\n") == 1 and f"{name}=0" in proc.stderr, proc.stderr
