"""Audio found by what a message holds: the recorder families and the generic array."""

from __future__ import annotations

from rosbags.typesys import get_types_from_msg

from contact_viewer.bag.audio_sources import GENERIC, match_audio, match_info
from contact_viewer.bag.msgdefs import FOXGLOVE_RAW_AUDIO, msg_text, typestore_with_audio
from contact_viewer.bag.roles import detect_roles
from contact_viewer.synthetic.recorders import MIC_BLOCK, mic_block_text


def _defs(ros_version: int, extra: dict[str, str] | None = None) -> dict[str, object]:
    store = typestore_with_audio(ros_version)
    for name, text in {MIC_BLOCK: mic_block_text(), **(extra or {})}.items():
        store.register(get_types_from_msg(text, name))
    return dict(store.fielddefs)


def test_each_family_by_its_fields() -> None:
    for ros_version in (1, 2):
        defs = _defs(ros_version)
        found = {t: match_audio(t, defs) for t in (
            "audio_common_msgs/msg/AudioData", "audio_common_msgs/msg/AudioDataStamped",
            "sounddevice_ros/msg/AudioData", "foxglove_msgs/msg/RawAudio",
            "naoqi_bridge_msgs/msg/AudioBuffer")}
        assert {t: (m.source.recorder, m.samples, m.coding) for t, m in found.items() if m} == {
            "audio_common_msgs/msg/AudioData": ("audio_common", "data", None),
            "audio_common_msgs/msg/AudioDataStamped": ("audio_common", "audio.data", None),
            "sounddevice_ros/msg/AudioData": ("sounddevice_ros", "data", "F32LE"),
            "foxglove_msgs/msg/RawAudio": ("foxglove_raw_audio", "data", None),
            "naoqi_bridge_msgs/msg/AudioBuffer": ("naoqi", "data", "S16LE")}
        assert match_info("sounddevice_ros/msg/AudioInfo", defs) is not None
        assert match_info("audio_common_msgs/msg/AudioInfo", defs) is not None
        # Images carry one uint8[] but are no audio unless named.
        assert match_audio("sensor_msgs/msg/Image", defs) is None


def test_a_vendored_copy_is_its_family_and_a_fork_is_not() -> None:
    defs = _defs(2, {"audio_tools/msg/AudioData": "uint8[] data",
                     "my_msgs/msg/RawAudio": msg_text(FOXGLOVE_RAW_AUDIO, 2),
                     "fork_msgs/msg/AudioData": "std_msgs/Header header\nfloat64[] data"})
    vendored = match_audio("audio_tools/msg/AudioData", defs)
    assert vendored is not None and vendored.source.recorder == "audio_common"
    raw = match_audio("my_msgs/msg/RawAudio", defs)
    assert raw is not None and raw.source.recorder == "foxglove_raw_audio"
    assert match_audio("fork_msgs/msg/AudioData", defs) is None
    fork = match_audio("fork_msgs/msg/AudioData", defs, generic=True)
    assert fork is not None and fork.source is GENERIC
    assert (fork.samples, fork.element, fork.coding, fork.stamp_field) == (
        "data", "float64", "F64LE", "header.stamp")


def test_generic_needs_exactly_one_variable_array() -> None:
    defs = _defs(1, {"lab_msgs/msg/Two": "float32[] left\nfloat32[] right",
                     "lab_msgs/msg/Fixed": "float64[9] covariance\nint32[] samples",
                     "lab_msgs/msg/Wrapped": "std_msgs/Header header\n"
                                             "mic_lab_msgs/MicBlock block"})
    assert match_audio("lab_msgs/msg/Two", defs, generic=True) is None
    fixed = match_audio("lab_msgs/msg/Fixed", defs, generic=True)
    assert fixed is not None and (fixed.samples, fixed.coding) == ("samples", "S32LE")
    wrapped = match_audio("lab_msgs/msg/Wrapped", defs, generic=True)
    assert wrapped is not None and wrapped.samples == "block.samples"


def test_roles_pick_the_recorders_info_topic() -> None:
    defs = _defs(1)
    topics = [("/audio", "sounddevice_ros/msg/AudioData"),
              ("/audio_info", "sounddevice_ros/msg/AudioInfo"),
              ("/other_info", "audio_common_msgs/msg/AudioInfo")]
    roles = detect_roles(topics, defs=defs)
    assert (roles.audio, roles.audio_info, roles.recorder) == (
        "/audio", "/audio_info", "sounddevice_ros")
    # Without definitions the families' own types are still known by name.
    assert detect_roles(topics).recorder == "sounddevice_ros"
