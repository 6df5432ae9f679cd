"""``labels export -f audacity --with-audio -o OUT.txt``: OUT.wav beside the labels, the
labels timed from the WAV's first sample. The WAV is read back with soundfile and the
planted click and contact are found in it by their samples and their energy, not by the
exporter's numbers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import soundfile
from command_bags import ROBOT_READ, TOLERANCE_S, probe_spec, robot_spec

from contact_viewer.cli import main
from contact_viewer.commands.labels_io import ExportSettings, export_label_files
from contact_viewer.commands.settings import AnalysisChoice, BagSettings
from contact_viewer.errors import ConfigError
from contact_viewer.synthetic import BagTruth, write_bag
from contact_viewer.units import NS_PER_S

pytestmark = pytest.mark.usefixtures("isolated")

#: The click planted in the audio, seconds from the bag's first message (before the contacts).
CLICK_S = 1.0


@pytest.fixture(scope="module")
def early_audio_bag(tmp_path_factory: pytest.TempPathFactory) -> BagTruth:
    """A probe bag whose first message is an audio buffer received at its end (no AudioInfo,
    no force): the audio's first sample lies one 4096-sample buffer (186 ms) before the bag's
    first message, so WAV time and bag time differ by more than any tolerance below."""
    spec = dataclasses.replace(probe_spec(), wrench=False, flashes_s=(CLICK_S,))
    return write_bag(tmp_path_factory.mktemp("early") / "probe_leaf1.bag", spec)


def _audacity(path: Path) -> list[tuple[float, float, str]]:
    """An Audacity label track read as Audacity reads it: start, end, label per line."""
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        start, end, label = line.split("\t")
        rows.append((float(start), float(end), label))
    return rows


def _energy_onset(x: np.ndarray, sr: int, around_s: float, *, half_s: float = 0.6) -> float:
    """Where the 10 ms RMS of ``x`` (mono) first rises past halfway (in dB) between its
    median before and after ``around_s``, within ``around_s ± half_s``: seconds of ``x``."""
    hop = sr // 100
    n = len(x) // hop
    rms = np.sqrt(np.mean(x[: n * hop].reshape(n, hop) ** 2, axis=1) + 1e-20)
    db = 20 * np.log10(rms)
    t = (np.arange(n) + 0.5) * hop / sr
    before = db[(t > around_s - half_s) & (t < around_s - 0.1)]
    after = db[(t > around_s + 0.1) & (t < around_s + half_s)]
    level = (np.median(before) + np.median(after)) / 2
    assert np.median(after) - np.median(before) > 3, "the contact is louder than the noise"
    window = np.flatnonzero((t > around_s - half_s) & (t < around_s + half_s) & (db > level))
    return float(t[window[0]] - 0.5 * hop / sr)


def test_the_wav_holds_the_bags_audio_and_the_labels_its_times(
        early_audio_bag: BagTruth, tmp_path: Path) -> None:
    truth = early_audio_bag
    out = tmp_path / "export" / "take.txt"
    run = export_label_files([truth.path], ExportSettings(format="audacity", out=out,
                                                          with_audio=True))
    assert run.failures == []
    [item] = run.exported
    wav = out.with_suffix(".wav")
    assert item.target == out and item.audio == wav and wav.is_file()
    x, sr = soundfile.read(str(wav), dtype="float32", always_2d=True)
    info = soundfile.info(str(wav))
    assert info.format == "WAV" and info.subtype == "FLOAT"
    assert sr == truth.sample_rate and x.shape == (truth.n_audio_samples, truth.channels)
    mono = x[:, 0]
    # The click is at its planted sample of the WAV: the WAV starts at the audio's sample 0.
    [click] = truth.flash_samples
    before_contacts = truth.contact_samples[0][0]  # the loudest sample before the contacts
    assert abs(int(np.argmax(np.abs(mono[:before_contacts]))) - click) <= 2
    # The bag's first message is this far into the WAV (the planted times, not the reader's).
    first_message_in_wav_s = (truth.start_ns - truth.audio_t0_ns) / NS_PER_S
    assert first_message_in_wav_s > 0.15
    assert item.audio_offset_s == pytest.approx(-first_message_in_wav_s, abs=1e-6)
    labels = _audacity(out)
    contacts = [(a, b) for a, b, label in labels if label == truth.label]
    assert len(contacts) == len(truth.contact_samples)
    for (start, end), (i0, i1) in zip(contacts, truth.contact_samples, strict=True):
        # The planted contact's samples, read as WAV seconds...
        assert abs(start - i0 / sr) <= TOLERANCE_S and abs(end - i1 / sr) <= TOLERANCE_S
        # ... and where the WAV itself gets louder.
        assert abs(start - _energy_onset(mono, sr, i0 / sr)) <= TOLERANCE_S
    # The same track without audio is in bag seconds: the WAV's times minus the offset.
    plain = export_label_files([truth.path], ExportSettings(format="audacity"))
    bag_contacts = [(float(a), float(b)) for a, b, label in
                    (line.split("\t") for line in plain.exported[0].text.splitlines())
                    if label == truth.label]
    for (start, _end), (bag_start, _bag_end), (ps, _pe) in zip(
            contacts, bag_contacts, truth.contacts_s, strict=True):
        assert abs(bag_start - ps) <= TOLERANCE_S
        assert start - bag_start == pytest.approx(first_message_in_wav_s, abs=2e-6)


def test_stereo_float_bag_keeps_its_channels_and_denoise_writes_the_denoised_mono(
        tmp_path: Path) -> None:
    truth = write_bag(tmp_path / "robot_trunk1.bag", robot_spec())
    raw = tmp_path / "raw" / "robot.txt"
    export_label_files([truth.path], ExportSettings(
        format="audacity", out=raw, with_audio=True, session=BagSettings(read=ROBOT_READ)))
    x, sr = soundfile.read(str(raw.with_suffix(".wav")), dtype="float32", always_2d=True)
    assert sr == 44100 and x.shape == (truth.n_audio_samples, 2)
    den = tmp_path / "den" / "robot.txt"
    run = export_label_files([truth.path], ExportSettings(
        format="audacity", out=den, with_audio=True,
        session=BagSettings(read=ROBOT_READ, analysis=AnalysisChoice(denoise="adaptive"))))
    assert run.failures == []
    y, sr2 = soundfile.read(str(den.with_suffix(".wav")), dtype="float32", always_2d=True)
    assert sr2 == sr and y.shape == (truth.n_audio_samples, 1)
    quiet = np.ones(len(y), dtype=bool)  # outside the planted contacts: the robot's hum
    for i0, i1 in truth.contact_samples:
        quiet[i0:i1] = False
    noise_raw = float(np.sqrt(np.mean(x[quiet].mean(axis=1) ** 2)))
    noise_den = float(np.sqrt(np.mean(y[quiet, 0] ** 2)))
    assert noise_den < 0.5 * noise_raw, (noise_den, noise_raw)


def test_with_audio_needs_an_audacity_file_and_a_bag(probe_bag: BagTruth, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    with pytest.raises(ConfigError, match="Audacity"):
        export_label_files([probe_bag.path], ExportSettings(format="csv", out=tmp_path / "a.csv",
                                                            with_audio=True))
    with pytest.raises(ConfigError, match=r"-o OUT\.txt"):
        export_label_files([probe_bag.path], ExportSettings(format="audacity", with_audio=True))
    assert main(["labels", "export", str(probe_bag.path), "-f", "tsv", "--with-audio", "-o",
                 str(tmp_path / "x.tsv")]) == 2
    err = capsys.readouterr().err
    assert "--with-audio" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.iterdir())


def test_cli_writes_out_wav_beside_out_txt(probe_bag: BagTruth, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "OUT.txt"
    assert main(["labels", "export", str(probe_bag.path), "-f", "audacity", "--with-audio",
                 "-o", str(out)]) == 0
    assert "first sample" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["OUT.txt", "OUT.wav"]
    x, sr = soundfile.read(str(tmp_path / "OUT.wav"), always_2d=True)
    assert sr == probe_bag.sample_rate and len(x) == probe_bag.n_audio_samples


def test_a_track_edited_against_the_wav_imports_back_in_bag_seconds(
        early_audio_bag: BagTruth, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Export with audio, import the track back ``--with-audio`` into a copy of the bag: the
    intervals are the bag's again, in seconds from its first message (the planted contacts);
    imported as plain bag seconds they would sit one buffer late."""
    import shutil

    from contact_viewer.commands.labels_io import ImportSettings, import_label_file

    truth = early_audio_bag
    track = tmp_path / "take.txt"
    [item] = export_label_files([truth.path], ExportSettings(
        format="audacity", out=track, with_audio=True)).exported
    twin = tmp_path / "twin" / truth.path.name
    twin.parent.mkdir()
    shutil.copy(truth.path, twin)
    result = import_label_file(track, twin, ImportSettings(with_audio=True))
    back = [(s.start_s, s.end_s, s.label) for s in result.segments]
    source = [(s.start_s, s.end_s, s.label) for s in item.segments
              if s.end_s > item.audio_offset_s]
    assert [x[2] for x in back] == [x[2] for x in source]
    assert [x[:2] for x in back] == [pytest.approx(x[:2], abs=2e-6) for x in source]
    contacts = [(a, b) for a, b, label in back if label == truth.label]
    for (start, _end), (ps, _pe) in zip(contacts, truth.contacts_s, strict=True):
        assert abs(start - ps) <= TOLERANCE_S
    plain = import_label_file(track, twin, ImportSettings())
    late = next(s.start_s for s in plain.segments if s.label == truth.label)
    assert late - contacts[0][0] == pytest.approx(-item.audio_offset_s, abs=2e-6)
    # The command line: the same numbers.
    assert main(["labels", "import", str(track), "--bag", str(twin), "--with-audio"]) == 0
    capsys.readouterr()
    from contact_viewer.labels.store import label_path, load_labels

    doc = load_labels(label_path(twin), expected_fingerprint=None)
    assert doc is not None and doc.history[-1].args["audio_offset_s"] == pytest.approx(
        item.audio_offset_s, abs=1e-6)
    assert [(s.start_s, s.end_s) for s in doc.segments] == [
        pytest.approx((a, b), abs=2e-6) for a, b, _label in back]
