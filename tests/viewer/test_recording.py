"""Real bags through the real ``contact-viewer BAG --save OUT.rrd`` (and ``log_bag``), read back.

Every recording here is written from a synthetic bag whose :class:`BagTruth` says what was
planted, saved to an ``.rrd`` and read back through ``rerun.chunk`` (``RrdReader``): the checks
are on what a viewer would load, not on what the logger meant to send.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa
import pyarrow.compute as pc
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from blueprints import paths
from contact_viewer.session.settings import SessionSettings
from contact_viewer.streams.read import read_bag
from contact_viewer.synthetic import BagTruth
from contact_viewer.units import NS_PER_S
from contact_viewer.viewer import bag_view
from contact_viewer.viewer.bag_view import log_bag
from contact_viewer.viewer.waveform import bin_samples

#: The installed console script, as a user runs it.
CLI = [str(Path(sys.executable).with_name("contact-viewer"))]
#: Stereo F32 fixture (no AudioInfo): what a user must tell the CLI about its audio.
STEREO_FLAGS = ["--audio-rate", "44100", "--audio-channels", "2", "--audio-format", "F32LE"]

#: The component that carries each LAYOUT entity's data (not its static style).
MAIN_COMPONENT = {
    paths.AUDIO_WAVEFORM: "Scalars:scalars",
    paths.AUDIO_DENOISED: "Scalars:scalars",
    paths.AUDIO_ENVELOPE: "Scalars:scalars",
    paths.AUDIO_T_CONTACT: "Scalars:scalars",
    paths.AUDIO_T_NON_CONTACT: "Scalars:scalars",
    paths.AUDIO_ENVELOPE_DB: "Scalars:scalars",
    paths.AUDIO_CLIP: "AssetAudio:blob",
    paths.MEL_FULL: "DepthImage:buffer",
    paths.MEL_LIVE: "DepthImage:buffer",
    paths.MEL_FULL_AXIS: "Points2D:positions",
    paths.MEL_FULL_CURSOR: "LineStrips2D:strips",
    paths.FORCE_XYZ: "Scalars:scalars",
    paths.TORQUE_XYZ: "Scalars:scalars",
    paths.FORCE_MAGNITUDE: "Scalars:scalars",
    paths.SEGMENTS_AUTO: "StateChange:state",
    paths.SEGMENT_EVENTS: "TextLog:text",
    paths.INFO: "TextDocument:text",
    paths.strip_lane(paths.SEGMENTS_AUTO): "Scalars:scalars",
    paths.STRIP_FORCE: "Scalars:scalars",
}
#: Logged static (no bag_time): the whole-bag spectrogram and the info panel.
STATIC_ENTITIES = {paths.MEL_FULL, paths.MEL_FULL_AXIS, paths.INFO}


def main_component(entity: str) -> str:
    if entity.startswith(paths.CAMERA_ROOT + "/"):
        return "EncodedImage:blob"
    return MAIN_COMPONENT[entity]


def expected_entities(truth: BagTruth) -> set[str]:
    """LAYOUT entities this bag must fill (no denoising configured; camera and force if any)."""
    out = {p for p, _ in paths.LAYOUT if not p.startswith(paths.CAMERA_ROOT + "/")}
    out.discard(paths.AUDIO_DENOISED)
    if truth.image_topic is not None:
        out.add(paths.camera(truth.image_topic))
    if not truth.spec.wrench:
        out -= {paths.FORCE_XYZ, paths.TORQUE_XYZ, paths.FORCE_MAGNITUDE, paths.STRIP_FORCE}
    return out


# -- reading an .rrd back ---------------------------------------------------------------------


@dataclass
class Rrd:
    """One saved recording, read back with ``rerun.chunk``."""

    path: Path
    application_id: str
    recording_id: str
    store: Any
    entities: set[str]
    _tables: dict[tuple[str, bool], pa.Table] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> Rrd:
        reader = RrdReader(path)
        recordings = list(reader.recordings())
        assert len(recordings) == 1, f"{path}: {recordings}"
        store = reader.stream().collect()
        return cls(path=path, application_id=recordings[0].application_id,
                   recording_id=recordings[0].recording_id, store=store,
                   entities=set(store.schema().entity_paths()))

    def table(self, entity: str, *, static: bool = False) -> pa.Table:
        key = (entity, static)
        if key not in self._tables:
            index = None if static else paths.TIMELINE
            self._tables[key] = self.store.reader(index=index, contents=entity).to_arrow_table()
        return self._tables[key]

    def rows(self, entity: str, component: str | None = None, *, static: bool = False
             ) -> pa.Table:
        """Rows of ``entity`` whose ``component`` (default: its main one) holds data,
        sorted by bag_time."""
        component = component or main_component(entity)
        table = self.table(entity, static=static)
        name = f"{entity}:{component}"
        if name not in table.column_names:
            return table.slice(0, 0)
        table = table.filter(pc.is_valid(table[name]))
        if not static:
            table = table.sort_by(paths.TIMELINE)
        return table

    def times_ns(self, entity: str, component: str | None = None) -> npt.NDArray[np.int64]:
        rows = self.rows(entity, component)
        return _int64(rows[paths.TIMELINE])

    def values(self, entity: str, component: str | None = None, *, static: bool = False
               ) -> list[Any]:
        """The main component's value of each row (one instance a row is unwrapped)."""
        component = component or main_component(entity)
        column = self.rows(entity, component, static=static)[f"{entity}:{component}"]
        return [v[0] if isinstance(v, list) and len(v) == 1 else v for v in column.to_pylist()]

    def scalars(self, entity: str) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(times, values (rows, series)) of a Scalars entity."""
        rows = self.rows(entity, "Scalars:scalars")
        column = rows[f"{entity}:Scalars:scalars"].combine_chunks()
        width = len(column[0]) if len(column) else 0
        flat = pc.list_flatten(column).to_numpy(zero_copy_only=False)
        return _int64(rows[paths.TIMELINE]), flat.reshape(len(column), width)

    def has_data(self, entity: str) -> bool:
        if entity not in self.entities:
            return False
        if entity in STATIC_ENTITIES:
            return self.rows(entity, static=True).num_rows > 0
        return self.rows(entity).num_rows > 0


def _int64(column: pa.ChunkedArray) -> npt.NDArray[np.int64]:
    """A timestamp column as int64 nanoseconds."""
    return np.asarray(column.cast(pa.int64()).to_numpy(), np.int64)


# -- running the viewer -----------------------------------------------------------------------


def run_cli(*args: str | Path, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    """``contact-viewer ARGS`` in a child process (as a user runs it), checked for success."""
    env = dict(os.environ)
    env.pop("DISPLAY", None)
    env.pop("WAYLAND_DISPLAY", None)
    proc = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env, check=False)
    assert proc.returncode == 0, f"contact-viewer {args} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc


def save_with_library(bag: Path, out: Path, settings: SessionSettings | None = None,
                      **kwargs: Any) -> bag_view.BagView:
    """``log_bag`` into ``rec.save(out)``, with the CLI's recording id."""
    from contact_viewer.bag.fingerprint import fingerprint

    rec = rr.RecordingStream(paths.APP_ID, recording_id=fingerprint(bag).recording_id)
    rec.save(out)
    rec.set_log_time_enabled(False)
    try:
        view = log_bag(bag, rec, settings, **kwargs)
    finally:
        rec.flush()
        rec.disconnect()
    return view


def rrd_name(truth: BagTruth) -> str:
    return truth.path.name.removesuffix(".bag") + ".rrd"


# -- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def other_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A different, short ROS 1 bag (another seed, one contact)."""
    from contact_viewer.synthetic import BagSpec, write_bag

    path = tmp_path_factory.mktemp("other") / "other_leaf2.bag"
    return write_bag(path, BagSpec(width=160, height=120, duration_s=4.0, seed=7,
                                   contacts=((1.0, 2.5),)))


@pytest.fixture(scope="module")
def cli_single(ros1_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    """``contact-viewer ros1_bag --save single.rrd`` (raw rgb8 frames -> JPEG)."""
    out = tmp_path_factory.mktemp("single") / "single.rrd"
    proc = run_cli(ros1_bag.path, "--save", out)
    assert f"{len(ros1_bag.image_times_ns)} frames" in proc.stdout, proc.stdout
    return Rrd.load(out)


@pytest.fixture(scope="module")
def cli_multi(mcap_bag: BagTruth, other_bag: BagTruth,
              tmp_path_factory: pytest.TempPathFactory) -> dict[str, Rrd]:
    """``contact-viewer mcap other --save DIR``: one .rrd per bag, by bag name."""
    out = tmp_path_factory.mktemp("multi") / "out"
    run_cli(mcap_bag.path, other_bag.path, "--save", out)
    return {p.name: Rrd.load(p) for p in sorted(out.iterdir())}


@pytest.fixture(scope="module")
def cli_raw(other_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    """``contact-viewer other --raw-images --save raw.rrd``."""
    out = tmp_path_factory.mktemp("raw") / "raw.rrd"
    run_cli(other_bag.path, "--raw-images", "--save", out)
    return Rrd.load(out)


@pytest.fixture(scope="module")
def library_single(ros1_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    out = tmp_path_factory.mktemp("library") / "library.rrd"
    view = save_with_library(ros1_bag.path, out)
    assert view.frames_logged == len(ros1_bag.image_times_ns)
    return Rrd.load(out)


@pytest.fixture(scope="module")
def cli_stereo(stereo_f32_bag: BagTruth, tmp_path_factory: pytest.TempPathFactory) -> Rrd:
    out = tmp_path_factory.mktemp("stereo") / "stereo.rrd"
    run_cli(stereo_f32_bag.path, *STEREO_FLAGS, "--save", out)
    return Rrd.load(out)


# -- content checks, shared ------------------------------------------------------------------


def check_layout(rrd: Rrd, truth: BagTruth) -> None:
    assert rrd.application_id == paths.APP_ID
    missing = sorted(e for e in expected_entities(truth) if not rrd.has_data(e))
    assert not missing, f"{rrd.path.name}: no data for {missing}; has {sorted(rrd.entities)}"
    # Nothing lands outside the documented tree (blueprint-free recording paths only).
    documented_roots = ("/audio", "/camera", "/force", "/segments", "/events", "/info",
                        "/model", "/strip", "/__properties")
    stray = sorted(e for e in rrd.entities if not e.startswith(documented_roots))
    assert not stray, f"entities outside the layout: {stray}"
    if truth.image_topic is None:
        assert not any(e.startswith(paths.CAMERA_ROOT) for e in rrd.entities)
    if not truth.spec.wrench:
        assert not rrd.has_data(paths.FORCE_XYZ) and not rrd.has_data(paths.TORQUE_XYZ)


def waveform_samples(rrd: Rrd, truth: BagTruth) -> tuple[npt.NDArray[np.int64],
                                                        npt.NDArray[np.float64]]:
    """(sample index, value) of every point of the raw waveform (its times back to samples)."""
    t, y = rrd.scalars(paths.AUDIO_WAVEFORM)
    index = np.round((t - truth.audio_t0_ns) * truth.sample_rate / NS_PER_S).astype(np.int64)
    return index, y[:, 0]


def check_audio(rrd: Rrd, truth: BagTruth) -> None:
    t, y = rrd.scalars(paths.AUDIO_WAVEFORM)
    assert y.shape[1] == 1, "waveform is the mono mix"
    assert np.all(np.diff(t) > 0), "waveform times strictly increase"
    # Per 1 ms bin its lowest and highest sample (viewer.waveform): one or two points in
    # every bin from the first sample's to the last one's, at sample times.
    index, _ = waveform_samples(rrd, truth)
    step = bin_samples(truth.sample_rate)
    per_bin = np.bincount(index // step)
    n_bins = -(-truth.n_audio_samples // step)
    assert per_bin.size == n_bins and per_bin.min() >= 1 and per_bin.max() <= 2, (
        per_bin.size, n_bins)
    assert index[0] >= 0 and index[-1] < truth.n_audio_samples
    assert np.abs(y).max() <= 1.0 and np.abs(y).max() > 0.05, "full-scale floats, not silence"
    # Envelope and thresholds cover the audio; T_contact is above T_non-contact.
    t_env, _ = rrd.scalars(paths.AUDIO_ENVELOPE)
    assert t_env[0] >= truth.audio_t0_ns and t_env[-1] <= t[-1] + 50_000_000
    _, hi = rrd.scalars(paths.AUDIO_T_CONTACT)
    _, lo = rrd.scalars(paths.AUDIO_T_NON_CONTACT)
    assert hi.shape == lo.shape == (2, 1) and hi[0, 0] > lo[0, 0] > 0
    # The clip is a WAV of the whole audio, logged at the bag's start and silence-padded up to
    # the first audio sample so it plays in step with the timeline.
    import wave

    (clip,) = rrd.values(paths.AUDIO_CLIP)
    lead = round((truth.audio_t0_ns - truth.start_ns) * truth.sample_rate / NS_PER_S)
    with wave.open(io.BytesIO(bytes(clip))) as w:
        assert w.getframerate() == truth.sample_rate
        assert w.getnframes() == truth.n_audio_samples + lead
        assert not any(w.readframes(lead)) if lead else True
    assert rrd.times_ns(paths.AUDIO_CLIP)[0] == truth.start_ns


def check_camera_times(rrd: Rrd, truth: BagTruth) -> None:
    assert truth.image_topic is not None
    entity = paths.camera(truth.image_topic)
    t = rrd.times_ns(entity)
    assert t.size == truth.image_times_ns.size, "one row per frame"
    period_ns = NS_PER_S / truth.spec.fps
    assert abs(int(t[0]) - int(truth.image_times_ns[0])) <= period_ns
    np.testing.assert_array_equal(t, truth.image_times_ns)  # receive clock, exactly


def check_segments(rrd: Rrd, truth: BagTruth) -> None:
    times = rrd.times_ns(paths.SEGMENTS_AUTO)
    states = rrd.values(paths.SEGMENTS_AUTO)
    assert len(times) == len(states) > 0
    starts = [int(t) for t, s in zip(times, states, strict=True) if s == truth.label]
    assert len(starts) == len(truth.contacts_s), (list(zip(times, states, strict=True)),
                                                  truth.contacts_s)
    tol_ns = 50_000_000
    for (s, e), t_start in zip(truth.contacts_s, starts, strict=True):
        planted_start = truth.start_ns + round(s * NS_PER_S)
        planted_end = truth.start_ns + round(e * NS_PER_S)
        assert abs(t_start - planted_start) <= tol_ns, (t_start - planted_start) / 1e6
        # The first change after the start leaves the contact class, at the planted end.
        i = int(np.searchsorted(times, t_start, side="right"))
        assert i < len(times) and states[i] != truth.label
        assert abs(int(times[i]) - planted_end) <= tol_ns, (int(times[i]) - planted_end) / 1e6
    # One event row per interval start and end.
    events = rrd.values(paths.SEGMENT_EVENTS)
    assert sum("start: contact" in str(x) for x in events) == len(truth.contacts_s)


def check_force(rrd: Rrd, truth: BagTruth) -> None:
    t, force = rrd.scalars(paths.FORCE_XYZ)
    t_torque, torque = rrd.scalars(paths.TORQUE_XYZ)
    np.testing.assert_array_equal(t_torque, t)
    w = np.concatenate([force, torque], axis=1)
    assert w.shape == (truth.n_wrench, 6)
    assert t[0] == truth.start_ns
    tm, m = rrd.scalars(paths.FORCE_MAGNITUDE)
    np.testing.assert_array_equal(tm, t)
    np.testing.assert_allclose(m[:, 0], np.linalg.norm(w[:, :3], axis=1), rtol=1e-9)
    # Pressing shows: |F| in a contact is well above |F| before the first one.
    s, e = truth.contacts_s[0]
    rel = (t - truth.start_ns) / NS_PER_S
    assert m[(rel > s + 0.3) & (rel < e - 0.3), 0].mean() > m[rel < s - 0.5, 0].mean() + 0.5


def check_info(rrd: Rrd, truth: BagTruth) -> None:
    (text,) = rrd.values(paths.INFO, static=True)
    assert truth.path.name in text
    for topic in truth.topics:
        assert topic in text


# -- tests: the default CLI save, and the library writing the same --------------------------


@pytest.fixture(params=["cli", "library"])
def ros1_rrd(request: pytest.FixtureRequest) -> Rrd:
    name = "cli_single" if request.param == "cli" else "library_single"
    return request.getfixturevalue(name)


def test_every_layout_entity_is_filled(ros1_rrd: Rrd, ros1_bag: BagTruth) -> None:
    check_layout(ros1_rrd, ros1_bag)
    assert not ros1_rrd.has_data(paths.AUDIO_DENOISED), "denoised without a noise reference"


def test_audio_waveform_is_each_milliseconds_lowest_and_highest_sample(
        ros1_rrd: Rrd, ros1_bag: BagTruth) -> None:
    check_audio(ros1_rrd, ros1_bag)
    # Sample-exact content: the points are the samples the reader decodes (S16LE codes k
    # come back as k / 32768), and in each bin its lowest and highest one.
    index, y = waveform_samples(ros1_rrd, ros1_bag)
    data = read_bag(ros1_bag.path)
    assert data.audio is not None
    mono = data.audio.mono
    np.testing.assert_array_equal(y, mono[index])
    step = bin_samples(ros1_bag.sample_rate)
    for k in range(0, mono.size // step):
        got = y[index // step == k]
        b = mono[k * step:(k + 1) * step]
        assert set(got.tolist()) == {float(b.min()), float(b.max())}, k
    codes = y * 32768
    np.testing.assert_array_equal(codes, np.round(codes))
    # louder in the contact: its bins span more
    i0, i1 = ros1_bag.contact_samples[0]
    inside = (index >= i0) & (index < i1)
    before = index < i0 // 2
    assert np.abs(y[inside]).mean() > 2 * np.abs(y[before]).mean()


def test_camera_rows_match_frames_and_raw_frames_become_jpeg(ros1_rrd: Rrd,
                                                             ros1_bag: BagTruth) -> None:
    from PIL import Image

    check_camera_times(ros1_rrd, ros1_bag)
    entity = paths.camera(ros1_bag.image_topic or "")
    medias = ros1_rrd.values(entity, "EncodedImage:media_type")
    assert set(medias) == {"image/jpeg"}
    blobs = ros1_rrd.values(entity)
    assert all(bytes(b[:3]) == b"\xff\xd8\xff" for b in blobs)
    assert ros1_bag.first_image is not None
    with Image.open(io.BytesIO(bytes(blobs[0]))) as img:
        first = np.asarray(img.convert("RGB"), np.int16)
    assert first.shape == ros1_bag.first_image.shape
    assert np.abs(first - ros1_bag.first_image).mean() < 6, "the JPEG is of the first frame"


def test_segment_lane_changes_at_planted_contacts(ros1_rrd: Rrd, ros1_bag: BagTruth) -> None:
    check_segments(ros1_rrd, ros1_bag)


def test_force_and_info(ros1_rrd: Rrd, ros1_bag: BagTruth) -> None:
    check_force(ros1_rrd, ros1_bag)
    check_info(ros1_rrd, ros1_bag)


def test_cli_and_library_write_the_same_recording(cli_single: Rrd, library_single: Rrd) -> None:
    assert cli_single.recording_id == library_single.recording_id
    assert {e for e in cli_single.entities} == {e for e in library_single.entities}
    for entity in (paths.AUDIO_WAVEFORM, paths.SEGMENTS_AUTO, paths.FORCE_MAGNITUDE):
        np.testing.assert_array_equal(cli_single.times_ns(entity), library_single.times_ns(entity))


def test_cli_embeds_the_default_blueprint(cli_single: Rrd) -> None:
    blueprints = list(RrdReader(cli_single.path).blueprints())
    assert blueprints, "no blueprint in the .rrd"
    assert all(b.application_id == paths.APP_ID for b in blueprints)


# -- compressed frames, raw frames, ROS 2 ---------------------------------------------------


def _bag_compressed_frames(truth: BagTruth) -> list[bytes]:
    from rosbags.highlevel import AnyReader

    with AnyReader([truth.path]) as reader:
        conns = [c for c in reader.connections if c.topic == truth.image_topic]
        return [bytes(reader.deserialize(raw, c.msgtype).data)
                for c, _, raw in reader.messages(connections=conns)]


def test_ros2_mcap_jpeg_frames_pass_through_byte_identical(cli_multi: dict[str, Rrd],
                                                           mcap_bag: BagTruth) -> None:
    rrd = cli_multi[rrd_name(mcap_bag)]
    check_layout(rrd, mcap_bag)
    check_audio(rrd, mcap_bag)
    check_camera_times(rrd, mcap_bag)
    check_segments(rrd, mcap_bag)
    check_force(rrd, mcap_bag)
    entity = paths.camera(mcap_bag.image_topic or "")
    stored = [bytes(b) for b in rrd.values(entity)]
    original = _bag_compressed_frames(mcap_bag)
    assert len(stored) == len(original) == mcap_bag.image_times_ns.size
    assert stored == original, "compressed frames were re-encoded, not passed through"
    assert set(rrd.values(entity, "EncodedImage:media_type")) == {"image/jpeg"}


def test_raw_images_flag_stores_raw_images(cli_raw: Rrd, other_bag: BagTruth) -> None:
    rrd, truth = cli_raw, other_bag
    entity = paths.camera(truth.image_topic or "")
    assert rrd.rows(entity, "EncodedImage:blob").num_rows == 0, "--raw-images still encoded"
    buffers = rrd.values(entity, "Image:buffer")
    assert len(buffers) == truth.image_times_ns.size
    np.testing.assert_array_equal(rrd.times_ns(entity, "Image:buffer"), truth.image_times_ns)
    (fmt, *_) = rrd.values(entity, "Image:format")
    assert (fmt["width"], fmt["height"]) == (truth.spec.width, truth.spec.height)
    assert truth.first_image is not None
    assert bytes(buffers[0]) == truth.first_image.tobytes(), "raw rgb8 frame, bit-exact"


# -- recording ids and several bags ---------------------------------------------------------


def test_several_bags_give_one_rrd_each_with_distinct_stable_ids(
        cli_multi: dict[str, Rrd], cli_single: Rrd, cli_raw: Rrd, library_single: Rrd,
        mcap_bag: BagTruth, other_bag: BagTruth) -> None:
    assert sorted(cli_multi) == sorted(rrd_name(t) for t in (mcap_bag, other_bag))
    ids = [r.recording_id for r in (*cli_multi.values(), cli_single)]
    assert len(set(ids)) == len(ids), ids
    # The same bag saved twice keeps its recording id: alone and among others (with another
    # flag), and by the CLI and by the library.
    assert cli_raw.recording_id == cli_multi[rrd_name(other_bag)].recording_id
    assert library_single.recording_id == cli_single.recording_id
    check_layout(cli_multi[rrd_name(other_bag)], other_bag)
    check_segments(cli_multi[rrd_name(other_bag)], other_bag)


def test_same_named_bags_in_different_folders_get_their_own_rrd(
        make_bag: Callable[..., BagTruth], tmp_path: Path) -> None:
    short = {"duration_s": 1.5, "contacts": ((0.4, 1.0),), "image_encoding": None,
             "wrench": False}
    first = make_bag(name="same_leaf1.bag", seed=1, **short)
    second = make_bag(name="same_leaf1.bag", seed=2, **short)
    out = tmp_path / "out"
    run_cli(first.path, second.path, "--save", out)
    saved = sorted(out.rglob("*.rrd"))
    assert len(saved) == 2, f"two bags, {len(saved)} recordings: {saved}"
    assert len({Rrd.load(p).recording_id for p in saved}) == 2


def test_recording_id_is_stable_across_saves_and_differs_between_bags(
        other_bag: BagTruth, make_bag: Callable[..., BagTruth], tmp_path: Path) -> None:
    # Library saves, so this costs little: the same bag twice, and a bag differing in one seed.
    a1, a2, b = tmp_path / "a1.rrd", tmp_path / "a2.rrd", tmp_path / "b.rrd"
    short = {"duration_s": 2.0, "contacts": ((0.5, 1.2),), "image_encoding": None}
    bag = make_bag(name="ids_leaf1.bag", seed=11, **short)
    twin = make_bag(name="ids_leaf1.bag", seed=12, **short)
    save_with_library(bag.path, a1)
    save_with_library(bag.path, a2)
    save_with_library(twin.path, b)
    id1, id2, id3 = (Rrd.load(p).recording_id for p in (a1, a2, b))
    assert id1 == id2
    assert id3 != id1


# -- other kinds of bags -------------------------------------------------------------------


def test_stereo_f32_without_audio_info(cli_stereo: Rrd, stereo_f32_bag: BagTruth) -> None:
    truth = stereo_f32_bag
    assert "/audio_info" not in truth.topics
    check_layout(cli_stereo, truth)
    check_audio(cli_stereo, truth)
    check_camera_times(cli_stereo, truth)
    check_segments(cli_stereo, truth)


def test_bag_without_camera_still_makes_a_recording(make_bag: Callable[..., BagTruth],
                                                    tmp_path: Path) -> None:
    truth = make_bag(name="nocam_twig1.bag", label="twig", duration_s=5.0,
                     contacts=((1.5, 3.0),), image_encoding=None)
    out = tmp_path / "nocam.rrd"
    view = save_with_library(truth.path, out)
    assert view.frames_logged == 0
    rrd = Rrd.load(out)
    check_layout(rrd, truth)
    check_audio(rrd, truth)
    check_segments(rrd, truth)
    check_force(rrd, truth)


def test_bag_without_wrench_still_makes_a_recording(make_bag: Callable[..., BagTruth],
                                                    tmp_path: Path) -> None:
    truth = make_bag(name="nowrench_trunk1.bag", label="trunk", duration_s=5.0,
                     contacts=((1.5, 3.0),), wrench=False)
    out = tmp_path / "nowrench.rrd"
    save_with_library(truth.path, out)
    rrd = Rrd.load(out)
    check_layout(rrd, truth)
    check_audio(rrd, truth)
    check_camera_times(rrd, truth)
    check_segments(rrd, truth)
    check_info(rrd, truth)


# -- streaming: data leaves while the bag is still being read ---------------------------------


class _SpyRecording:
    """A real RecordingStream that notes, at every send, how far the bag pass had got."""

    def __init__(self, rec: rr.RecordingStream, progress: dict[str, Any]) -> None:
        self._rec = rec
        self._progress = progress
        self.sends: list[tuple[str, int, int, bool]] = []  # entity, rows, frames read, reading

    def _note(self, entity: str, rows: int) -> None:
        p = self._progress
        self.sends.append((entity, rows, p["frames_read"], p["reading"]))

    def send_columns(self, entity: str, indexes: Any, columns: Any, **kw: Any) -> None:
        rows = len(indexes[0].as_arrow_array())
        self._note(entity, rows)
        self._rec.send_columns(entity, indexes=indexes, columns=columns, **kw)

    def log(self, entity: str, *args: Any, **kw: Any) -> None:
        self._note(entity, 1)
        self._rec.log(entity, *args, **kw)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._rec, name)


def _settled_size(path: Path, *, quiet_s: float = 0.3, within_s: float = 10.0) -> int:
    """The file's size once its writer has caught up: unchanged for ``quiet_s`` seconds.

    A fixed sleep was not enough on a loaded machine (the file sink's writer thread lagged
    behind what had been sent); waiting for the size to settle still measures only what was
    sent before the read ended, since nothing new is logged meanwhile.
    """
    deadline = time.monotonic() + within_s
    size = path.stat().st_size
    while time.monotonic() < deadline:
        time.sleep(quiet_s)
        now = path.stat().st_size
        if now == size:
            return size
        size = now
    return size


def test_frames_and_audio_leave_while_the_bag_is_read(ros1_bag: BagTruth, tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """Camera and audio data go to the sink in batches during read_bag, not after it.

    ``read_bag`` is wrapped so that each frame it hands on is counted and the end of the pass
    is known; the recording notes that count at every send. The .rrd file itself must have
    grown by most of the camera data before the pass ends.
    """
    n_frames = ros1_bag.image_times_ns.size
    progress: dict[str, Any] = {"frames_read": 0, "reading": False, "roles_at": None}
    out = tmp_path / "stream.rrd"
    size_at_end: dict[str, int] = {}
    import contact_viewer.streams.read as read_module

    real_read_bag = read_module.read_bag

    def counting_read_bag(path: Path, options: Any = None, *, frame_sink: Any = None,
                          **kw: Any) -> Any:
        def sink(frame: Any) -> None:
            progress["frames_read"] += 1
            frame_sink(frame)

        progress["reading"] = True
        try:
            return real_read_bag(path, options, frame_sink=sink, **kw)
        finally:
            progress["reading"] = False
            size_at_end["bytes"] = _settled_size(out)

    monkeypatch.setattr(read_module, "read_bag", counting_read_bag)  # the session's reader
    rec = rr.RecordingStream(paths.APP_ID, recording_id="streaming-test")
    rec.save(out)
    rec.set_log_time_enabled(False)
    spy = _SpyRecording(rec, progress)

    def on_roles(roles: Any) -> None:
        progress["roles_at"] = (len(spy.sends), progress["frames_read"])

    try:
        log_bag(ros1_bag.path, spy, on_roles=on_roles)  # type: ignore[arg-type]
    finally:
        rec.flush()
        rec.disconnect()

    camera = paths.camera(ros1_bag.image_topic or "")
    cam_sends = [s for s in spy.sends if s[0] == camera]
    during = [s for s in cam_sends if s[3]]
    assert len(during) >= 3, f"camera sent in {len(during)} batches during the pass: {cam_sends}"
    # The first batch left while most of the bag was still unread...
    assert during[0][2] <= n_frames // 4, during[0]
    # ...and all but the last bounded batch left before the pass ended.
    sent_during = sum(rows for _, rows, _, _ in during)
    assert sent_during >= n_frames - 60, (sent_during, n_frames)
    assert sum(rows for _, rows, _, _ in cam_sends) == n_frames
    # Audio is streamed too: several waveform blocks before the pass ends.
    wave_during = [s for s in spy.sends if s[0] == paths.AUDIO_WAVEFORM and s[3]]
    assert len(wave_during) >= 2 and wave_during[0][2] < n_frames // 2, wave_during
    # The layout callback ran before any frame was read or sent.
    assert progress["roles_at"] is not None and progress["roles_at"][1] == 0
    assert not any(s[0] == camera for s in spy.sends[: progress["roles_at"][0]])
    # Bytes really left for the file during the pass: most of the final (camera-dominated) size.
    final = out.stat().st_size
    assert size_at_end["bytes"] > 0.5 * final, (size_at_end, final)
    assert Rrd.load(out).times_ns(camera).size == n_frames
