"""Which topic plays which role, by message type, with overrides."""

from __future__ import annotations

import pytest
from rosbags.highlevel import AnyReader

from contact_viewer.bag.roles import TopicOverrides, detect_roles
from contact_viewer.errors import ConfigError
from contact_viewer.synthetic import BagTruth

AUDIO = "audio_common_msgs/msg/AudioData"
STAMPED = "audio_common_msgs/msg/AudioDataStamped"
INFO = "audio_common_msgs/msg/AudioInfo"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
WRENCH = "geometry_msgs/msg/WrenchStamped"

REALSENSE = [
    ("/audio", AUDIO),
    ("/audio_info", INFO),
    ("/camera1/depth/image_rect_raw", IMAGE),
    ("/camera1/infra1/image_rect_raw", IMAGE),
    ("/camera1/color/image_raw/compressed", COMPRESSED),
    ("/camera1/color/image_raw", IMAGE),
    ("/ft_sensor", WRENCH),
    ("/tf", "tf2_msgs/msg/TFMessage"),
]


def test_roles_of_a_generated_bag(ros1_bag: BagTruth) -> None:
    with AnyReader([ros1_bag.path]) as reader:
        topics = [(c.topic, c.msgtype) for c in reader.connections]
    roles = detect_roles(topics)
    assert roles.audio == "/audio" and roles.audio_info == "/audio_info"
    assert roles.image == ros1_bag.image_topic and roles.cameras == (ros1_bag.image_topic,)
    assert roles.wrench == "/ft_sensor"
    assert roles.notes == ()
    assert roles.to_dict() == {"audio": "/audio", "audio_info": "/audio_info",
                               "image": ros1_bag.image_topic,
                               "cameras": [ros1_bag.image_topic], "wrench": "/ft_sensor",
                               "recorder": "audio_common"}


def test_colour_camera_first_depth_last() -> None:
    roles = detect_roles(REALSENSE)
    assert roles.image == "/camera1/color/image_raw"
    assert roles.cameras[0] == "/camera1/color/image_raw"
    assert set(roles.cameras) == {t for t, m in REALSENSE if m in (IMAGE, COMPRESSED)}
    assert roles.cameras[-2:] in (
        ("/camera1/depth/image_rect_raw", "/camera1/infra1/image_rect_raw"),
        ("/camera1/infra1/image_rect_raw", "/camera1/depth/image_rect_raw"),
    )


def test_image_override_becomes_primary() -> None:
    roles = detect_roles(REALSENSE, TopicOverrides(image="/camera1/depth/image_rect_raw"))
    assert roles.image == "/camera1/depth/image_rect_raw"
    assert roles.cameras[0] == roles.image and len(roles.cameras) == 4


def test_several_audio_topics_prefer_audio_and_note_it() -> None:
    topics = [("/mic2/audio", STAMPED), ("/audio", AUDIO), ("/mic2/audio_info", INFO),
              ("/audio_info", INFO)]
    roles = detect_roles(topics)
    assert roles.audio == "/audio" and roles.audio_info == "/audio_info"
    assert any("audio: chose /audio" in n and "--audio-topic" in n for n in roles.notes)

    other = detect_roles(topics, TopicOverrides(audio="/mic2/audio"))
    assert other.audio == "/mic2/audio"
    assert other.audio_info == "/mic2/audio_info"  # the info beside the chosen audio topic


def test_shortest_name_wins_without_the_preferred_topic() -> None:
    roles = detect_roles([("/robot/contact_mic/audio", AUDIO), ("/mic/audio", AUDIO),
                          ("/robot/ft", WRENCH), ("/robot/ft_raw", "geometry_msgs/msg/Wrench")])
    assert roles.audio == "/mic/audio"
    assert roles.wrench == "/robot/ft"
    assert len(roles.notes) == 2


def test_no_streams() -> None:
    roles = detect_roles([("/tf", "tf2_msgs/msg/TFMessage")])
    assert (roles.audio, roles.audio_info, roles.image, roles.cameras, roles.wrench) == (
        None, None, None, (), None)


@pytest.mark.parametrize("kind", ["audio", "image", "wrench"])
def test_override_not_in_bag_lists_candidates(kind: str) -> None:
    with pytest.raises(ConfigError, match=f"--{kind}-topic /nope is not in the bag") as err:
        detect_roles(REALSENSE, TopicOverrides(**{kind: "/nope"}))
    expected = {"audio": "/audio", "image": "/camera1/color/image_raw", "wrench": "/ft_sensor"}
    assert expected[kind] in str(err.value)
