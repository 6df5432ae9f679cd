"""BagSession on real generated bags, written the way recorders write them (4096-sample
buffers received at their end, no AudioInfo, a robot's loud steady rumble): its timebase,
label file (found, loaded, checked for staleness, saved), intervals, force check, window
plan truth against the planted contacts, and nearest camera frames against the bag's own
frame times."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from contact_viewer.errors import LabelFileError
from contact_viewer.labels.schema import LabelFile
from contact_viewer.labels.store import label_path, load_labels, save_labels
from contact_viewer.segments.params import SegmentationParams
from contact_viewer.segments.segment import Segment
from contact_viewer.session.bag_session import BagSession
from contact_viewer.session.settings import SessionSettings
from contact_viewer.session.windows import NO_FRAME, nearest_frame_times
from contact_viewer.streams.options import ReadOptions
from contact_viewer.streams.read import read_bag
from contact_viewer.streams.types import ImageFrame
from contact_viewer.synthetic import BagSpec, BagTruth, write_bag

NS = 1_000_000_000
TOLERANCE_S = 0.05
FLASH_S = 7.0
RECORDER: dict[str, Any] = {
    "label": "leaf", "embodiment": "robot", "samples_per_message": 4096, "audio_info": False,
    "duration_s": 8.0, "contacts": ((1.5, 3.5), (4.5, 5.8)), "flashes_s": (FLASH_S,),
    "width": 48, "height": 32, "fps": 23.0, "seed": 11}


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    return write_bag(tmp_path_factory.mktemp("session") / "robot_leaf1.bag", BagSpec(**RECORDER))


@pytest.fixture
def bag(recorded: BagTruth, tmp_path: Path) -> Path:
    """A private copy (label files go beside it)."""
    return Path(shutil.copy(recorded.path, tmp_path / recorded.path.name))


def _contacts(segments: tuple[Segment, ...]) -> list[tuple[float, float]]:
    return [(s.start_s, s.end_s) for s in segments if s.contact]


def test_timebase_and_automatic_intervals(bag: Path, recorded: BagTruth) -> None:
    session = BagSession.open(bag)
    tb = session.timebase
    assert (tb.start_ns, tb.audio_start_ns, tb.sample_rate) == (
        recorded.start_ns, recorded.audio_t0_ns, recorded.sample_rate)
    # No label file yet: the automatic segmentation, at the planted times.
    assert session.labels is None and session.truth_source == "segmentation"
    assert session.label_file == label_path(bag)
    found = _contacts(session.segments)
    assert len(found) == len(recorded.contacts_s), found
    for (a, b), (s, e) in zip(found, recorded.contacts_s, strict=True):
        assert abs(a - s) < TOLERANCE_S and abs(b - e) < TOLERANCE_S, (found, recorded.contacts_s)
    assert all(s.label == "leaf" for s in session.segments if s.contact)
    # Force agrees with the planted contacts too (its intervals on the same time base).
    force = session.force
    assert force is not None and len(force.intervals) == len(recorded.contacts_s)
    for (a, b), (s, e) in zip(force.intervals, recorded.contacts_s, strict=True):
        assert abs(a - s) < 0.1 and abs(b - e) < 0.1


def test_the_flash_is_heard_and_seen_at_the_same_time(bag: Path, recorded: BagTruth) -> None:
    """The planted click (audio sample) and white frame (frame time) line up through the
    timebase and the nearest-frame rule: audio and camera share one clock."""
    session = BagSession.open(bag, SessionSettings(label_policy="ignore"))
    (sample,), (frame,) = recorded.flash_samples, recorded.flash_frames
    click_ns = session.timebase.sample_to_ns(sample)
    assert session.timebase.to_s(click_ns) == pytest.approx(FLASH_S, abs=1 / recorded.sample_rate)
    picked = nearest_frame_times(session.data.image_times_ns, [click_ns], max_gap_s=None)
    assert picked[0] == recorded.image_times_ns[frame]


def test_label_file_found_loaded_saved_and_checked(bag: Path) -> None:
    first = BagSession.open(bag)
    doc = first.new_labels()
    assert first.save_labels(doc) == label_path(bag) and label_path(bag).exists()
    # The session follows what it saved.
    assert first.truth_source == "label_file" and first.segments == doc.segments
    again = BagSession.open(bag)
    assert again.stored_labels == load_labels(label_path(bag), expected_fingerprint=None)
    assert again.labels is not None and again.labels.status == "same"
    assert again.truth_source == "label_file" and not again.analysed, \
        "a label file of this reading needs no segmentation"
    # Another reading of the same bytes (44.1 kHz assumed, as a wrong --audio-rate would):
    # the automatic intervals are recomputed and the warning names the file and the change.
    stale = BagSession.open(bag, SessionSettings(read=ReadOptions(audio_rate=44100,
                                                                  force_reading=True)))
    assert stale.labels is not None and stale.labels.status == "changed"
    assert "rate 22050 -> 44100 Hz" in stale.labels.changes
    assert any(str(label_path(bag)) in w and "another reading" in w for w in stale.warnings)
    # ...at half the planted times (the same samples read twice as fast).
    halved = _contacts(stale.segments)
    assert halved and abs(halved[0][0] - 1.5 / 2) < 2 * TOLERANCE_S


def test_label_file_intervals_are_the_truth(bag: Path) -> None:
    odd = (Segment(0.2, 2.6, True, "twig", "manual"), Segment(2.6, 4.0, False, "ambient", "manual"))
    save_labels(label_path(bag), LabelFile(
        bag_name=bag.name, fingerprint=BagSession.open(bag, SessionSettings(
            label_policy="ignore")).fingerprint.to_dict(),
        label="leaf", preset=None, params=SegmentationParams().to_dict(), algorithm_version=1,
        segments=odd))
    session = BagSession.open(bag)
    assert session.segments == odd and session.truth_source == "label_file"
    assert session.labels is not None and session.labels.status == "unknown"  # no reading
    # Given intervals win over the file; ``ignore`` never looks at it.
    session.use_segments(())
    assert session.segments == () and session.truth_source == "given"
    ignored = BagSession.open(bag, SessionSettings(label_policy="ignore"))
    assert ignored.labels is None and ignored.truth_source == "segmentation"


def test_a_corrupt_label_file(bag: Path) -> None:
    label_path(bag).write_text("{not json", encoding="utf-8")
    with pytest.raises(LabelFileError) as err:
        BagSession.open(bag)
    assert err.value.path == label_path(bag)
    fallback = BagSession.open(bag, SessionSettings(label_policy="fallback"))
    assert fallback.labels is None and fallback.truth_source == "segmentation"
    assert any(str(label_path(bag)) in w and "automatic intervals" in w
               for w in fallback.warnings)
    assert label_path(bag).read_text(encoding="utf-8") == "{not json", "left as it is"


def _majority(a: float, b: float, segments: tuple[Segment, ...]) -> str | None:
    cover: dict[str, float] = {}
    for s in segments:
        cover[s.label] = cover.get(s.label, 0.0) + max(0.0, min(b, s.end_s) - max(a, s.start_s))
    best = max(cover, key=lambda k: cover[k]) if cover else None
    if best is None or cover[best] < (b - a) / 2 - 1e-9:
        return None
    return best if sum(c >= (b - a) / 2 - 1e-9 for c in cover.values()) == 1 else None


def test_window_plan_truth_against_the_planted_contacts(bag: Path, recorded: BagTruth) -> None:
    offset_s = (recorded.audio_t0_ns - recorded.start_ns) / NS
    duration_s = recorded.n_audio_samples / recorded.sample_rate
    planted = []
    edges = [0.0]
    for s, e in recorded.contacts_s:
        planted += [Segment(edges[-1], s, False, "ambient"), Segment(s, e, True, "leaf")]
        edges.append(e)
    planted.append(Segment(edges[-1], offset_s + duration_s, False, "ambient"))
    # The planted intervals as the truth: the majority rule, counted by hand.
    session = BagSession.open(bag)
    session.use_segments(tuple(planted))
    plan = session.window_plan(0.8, 0.4)
    assert len(plan) == int(np.floor((duration_s - 0.8) / 0.4 + 1e-9)) + 1
    for i, w in enumerate(plan.windows):
        a, b = w.start_s + offset_s, w.end_s + offset_s  # seconds from the bag's start
        assert plan.bag_span_s(i) == pytest.approx((a, b), abs=1e-12)
        assert w.truth == _majority(a, b, tuple(planted)), (a, b, w)
    assert {w.truth for w in plan.windows} == {"leaf", "ambient"}
    # The segmentation's truth: every window 0.15 s clear of a planted onset, end or click
    # (the flash) gets the planted class.
    onsets_ends = [x for contact in recorded.contacts_s for x in contact] + [FLASH_S]
    auto = BagSession.open(bag).window_plan(0.8, 0.4)
    clear = 0
    for i, w in enumerate(auto.windows):
        a, b = plan.bag_span_s(i)
        if any(a - 0.15 < x < b + 0.15 for x in onsets_ends):
            continue
        clear += 1
        assert w.truth == _majority(a, b, tuple(planted)) is not None, (a, b, w)
    assert clear >= 5


def test_nearest_frames_are_the_bags_frames(bag: Path, recorded: BagTruth) -> None:
    every: dict[int, ImageFrame] = {}

    def keep(frame: ImageFrame) -> None:
        every.setdefault(frame.t_ns, frame)

    read_bag(bag, frame_sink=keep)
    times = recorded.image_times_ns
    np.testing.assert_array_equal(np.sort(np.fromiter(every, np.int64)), times)
    session = BagSession.open(bag, SessionSettings(label_policy="ignore"))
    for gap_s in (0.5, 0.01):  # 0.01 s: under a quarter of the 43 ms frame period
        plan = session.window_plan(0.8, 0.4, max_frame_gap_s=gap_s)
        centres = [recorded.audio_t0_ns + round(w.center_s * NS) for w in plan.windows]
        np.testing.assert_array_equal(plan.centres_ns(), centres)
        missing = 0
        for i, c in enumerate(centres):
            d = np.abs(times - c)
            nearest = int(times[np.flatnonzero(d == d.min())[0]])  # ties: the earlier
            if d.min() > gap_s * NS:
                assert plan.frame_times_ns[i] == NO_FRAME
                missing += 1
            else:
                assert plan.frame_times_ns[i] == nearest
        assert plan.n_without_frame == missing
        if gap_s == 0.01:
            assert 0 < missing < len(plan), "some centres are more than 10 ms from a frame"
    # The frames handed to a model are those frames' pixels, read in one more pass.
    plan = session.window_plan(0.8, 0.4)
    source = plan.frame_source()
    assert not source.loaded
    for w, t in zip(plan.windows, plan.frame_times_ns.tolist(), strict=True):
        px = every[t].pixels
        assert px is not None
        np.testing.assert_array_equal(source(w.center_s), px)
    assert source.loaded and set(source.frames or {}) == set(plan.frame_times_ns.tolist())


def test_new_intervals_compare_with_the_force_contact_found_once(
        bag: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each change of the intervals redoes the force check's comparison (equal to a fresh
    check of the same intervals) but not the force contact, which depends on the force only."""
    from contact_viewer.session import analysis

    session = BagSession.open(bag)
    first = session.force
    assert first is not None and first.disagreement.seconds < 0.5  # the planted contacts
    found: list[int] = []
    real = analysis.force_contact

    def counted(*args: Any, **kwargs: Any) -> Any:
        found.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(analysis, "force_contact", counted)
    shifted = tuple(Segment(s.start_s + 0.6, s.end_s + 0.6, s.contact, s.label, "manual")
                    for s in session.segments)
    for segments in (shifted, ()):
        session.use_segments(segments)
        check = session.force
        assert check is not None and found == []
        assert (check.threshold_n, check.intervals) == (first.threshold_n, first.intervals)
        fresh = analysis.force_check(session.data, segments)  # the oracle
        found.clear()
        assert check == fresh and check.disagreement != first.disagreement
    assert session.force is check
