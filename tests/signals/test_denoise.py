"""Reference denoising: a steady hum in the reference goes, the contact stays, the reference matters.

Levels are measured independently of the gate: the power in a frequency band from one numpy
FFT of the stretch, before and after, against the planted hum and the planted contact alone.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
import soundfile as sf

from contact_viewer.errors import ConfigError
from contact_viewer.signals.denoise import denoise, load_noise_reference, spectral_gate
from contact_viewer.synthetic.sounds import CONTACT_RMS, background_noise, contact_sound

SR = 22050
#: The probe noise's mains hum: 50, 100, 150, 250 Hz. The leaf contact: 2.5-10 kHz.
HUM_BAND = (40.0, 300.0)
CONTACT_BAND = (3000.0, 9000.0)
CONTACT = (4 * SR, 7 * SR)  # planted contact, samples


def band_db(x: npt.NDArray[np.floating], lo: float, hi: float, sr: float = SR) -> float:
    """Mean power in [lo, hi) Hz of ``x``, dB (one FFT of the whole stretch)."""
    spec = np.fft.rfft(np.asarray(x, np.float64))
    f = np.fft.rfftfreq(len(x), 1.0 / sr)
    return float(10 * np.log10(np.sum(np.abs(spec[(f >= lo) & (f < hi)]) ** 2) / len(x)))


def hum_noise(n: int, seed: int, embodiment: str = "probe") -> npt.NDArray[np.float32]:
    """The embodiment's noise with its steady hum 10x louder than nominal (hum RMS ~0.035)."""
    return background_noise(n, SR, embodiment=embodiment,  # type: ignore[arg-type]
                            rng=np.random.default_rng(seed), hum_gain=10.0)


@pytest.fixture(scope="module")
def scene() -> dict[str, npt.NDArray[np.float32]]:
    """10 s of loud hum with a quiet leaf contact (6 dB below the noise) from 4 to 7 s."""
    noise = hum_noise(10 * SR, seed=0)
    noise_rms = float(np.sqrt(np.mean(noise.astype(np.float64) ** 2)))
    i0, i1 = CONTACT
    contact = contact_sound("leaf", i1 - i0, SR, np.random.default_rng(2))
    contact = (contact * (0.5 * noise_rms / CONTACT_RMS["leaf"])).astype(np.float32)
    y = noise.copy()
    y[i0:i1] += contact
    # The references: the same noise recorded apart (another realisation), and another
    # embodiment's noise (the robot's motors) with the same gain.
    return {"y": y, "contact": contact, "ref": hum_noise(4 * SR, seed=1),
            "wrong_ref": hum_noise(4 * SR, seed=1, embodiment="robot")}


def test_hum_in_the_reference_drops_10_db_and_the_contact_band_stays(scene: dict) -> None:
    y, contact = scene["y"], scene["contact"]
    assert band_db(y[SR:3 * SR], *HUM_BAND) > band_db(contact, *HUM_BAND) + 30, "hum not loud"
    out = spectral_gate(y, SR, scene["ref"])
    assert out.shape == y.shape and out.dtype == np.float32

    quiet = slice(SR, 3 * SR)
    inside = slice(CONTACT[0] + SR // 2, CONTACT[1] - SR // 2)
    for part in (quiet, inside):
        drop = band_db(y[part], *HUM_BAND) - band_db(out[part], *HUM_BAND)
        assert drop >= 10.0, (part, drop)
    # The contact's own band keeps the planted contact's power within 3 dB.
    planted = contact[inside.start - CONTACT[0]:inside.stop - CONTACT[0]]
    assert abs(band_db(out[inside], *CONTACT_BAND) - band_db(planted, *CONTACT_BAND)) <= 3.0


def test_a_different_reference_gives_a_different_result(scene: dict) -> None:
    y = scene["y"]
    right = spectral_gate(y, SR, scene["ref"])
    wrong = spectral_gate(y, SR, scene["wrong_ref"])
    assert not np.allclose(right, wrong, atol=1e-4)
    quiet = slice(SR, 3 * SR)
    drop_right = band_db(y[quiet], *HUM_BAND) - band_db(right[quiet], *HUM_BAND)
    drop_wrong = band_db(y[quiet], *HUM_BAND) - band_db(wrong[quiet], *HUM_BAND)
    # The robot's reference has no 50 Hz mains hum: it leaves most of it.
    assert drop_wrong < 10.0 <= drop_right, (drop_right, drop_wrong)


def test_denoise_modes(scene: dict) -> None:
    y = scene["y"][: 3 * SR]
    ref = scene["ref"]
    np.testing.assert_array_equal(denoise(y, SR, ref, mode="reference"), spectral_gate(y, SR, ref))
    np.testing.assert_array_equal(denoise(y, SR, ref, mode="off"), y)
    with pytest.raises(ConfigError, match="needs a noise reference"):
        denoise(y, SR, None, mode="reference")
    with pytest.raises(ConfigError, match="denoise mode='loud' is out of range: must be one of "
                                          "'off', 'reference', 'adaptive'"):
        denoise(y, SR, ref, mode="loud")  # type: ignore[arg-type]


def test_adaptive_mode_uses_no_reference_and_still_lowers_steady_noise(scene: dict) -> None:
    y = scene["y"][: 6 * SR]
    out = denoise(y, SR, None, mode="adaptive")
    assert out.shape == y.shape
    quiet = slice(2 * SR, 3 * SR)  # after noisereduce's 2 s time constant has settled
    assert band_db(y[quiet], *HUM_BAND) - band_db(out[quiet], *HUM_BAND) > 3.0


def test_the_gate_matches_noisereduce_stationary_mode(scene: dict) -> None:
    """An independent implementation of the same algorithm: in every band, both keep the
    same level within 1.5 dB, or both remove more than 20 dB (what is left of a removed
    hum differs: noisereduce also fades the lowest bins, where its mask smoothing meets
    zeros beyond 0 Hz)."""
    noisereduce = pytest.importorskip("noisereduce")
    y, ref = scene["y"], scene["ref"]
    ours = spectral_gate(y, SR, ref)
    theirs = noisereduce.reduce_noise(y=y, sr=SR, y_noise=ref, stationary=True,
                                      prop_decrease=1.0)
    for part in (slice(SR, 3 * SR), slice(CONTACT[0] + SR // 2, CONTACT[1] - SR // 2)):
        for band in (HUM_BAND, CONTACT_BAND, (300.0, 2500.0)):
            before = band_db(y[part], *band)
            gain_ours = band_db(ours[part], *band) - before
            gain_theirs = band_db(theirs[part], *band) - before
            assert (abs(gain_ours - gain_theirs) <= 1.5
                    or max(gain_ours, gain_theirs) < -20.0), (part, band, gain_ours, gain_theirs)


def test_nothing_gated_reconstructs_the_signal() -> None:
    rng = np.random.default_rng(5)
    y = (0.1 * rng.standard_normal(3 * SR + 77)).astype(np.float32)
    silence = np.zeros(SR, np.float32)  # every bin of y is above a silent reference
    np.testing.assert_allclose(spectral_gate(y, SR, silence), y, atol=1e-5)
    np.testing.assert_allclose(spectral_gate(y, SR, y, prop_decrease=0.0), y, atol=1e-5)


def test_block_processing_does_not_change_the_result(scene: dict) -> None:
    y, ref = scene["y"], scene["ref"]
    whole = spectral_gate(y, SR, ref, block_frames=100_000)
    blocks = spectral_gate(y, SR, ref, block_frames=37)
    np.testing.assert_allclose(blocks, whole, atol=1e-6)


def test_noise_reference_file(tmp_path: Path, scene: dict) -> None:
    wav = tmp_path / "robo_humming.wav"
    sf.write(wav, scene["ref"], 44100, subtype="FLOAT")  # another rate: resampled to SR
    loaded = load_noise_reference(wav, SR)
    assert loaded.dtype == np.float32 and len(loaded) == pytest.approx(len(scene["ref"]) / 2,
                                                                       abs=2)
    missing = tmp_path / "nope.wav"
    with pytest.raises(ConfigError) as err:
        load_noise_reference(missing, SR)
    assert err.value.path == missing and "cannot read noise reference" in str(err.value)
