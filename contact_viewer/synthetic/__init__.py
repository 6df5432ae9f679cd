"""Seeded synthetic contact-microphone bags for the demo, the tests and the benchmarks.

:func:`write_bag` writes a real ROS 1 ``.bag`` or ROS 2 mcap bag (``/audio``,
``/audio_info``, a camera topic, ``/ft_sensor``) described by a :class:`BagSpec` and returns
a :class:`BagTruth` of what was planted (contact intervals, audio sample count and time of
sample 0, image times, the first frame). :func:`write_demo_bags` writes a small labelled set
plus the ``humming.wav`` / ``robo_humming.wav`` noise references. The signal and picture
generators live in :mod:`.sounds` and :mod:`.scene`; time conventions are documented in
:mod:`.bag`. ``BagSpec.for_recorder("sounddevice_ros")`` (or ``"foxglove_raw_audio"``,
``"naoqi"``, ``"generic"``) writes the audio the way that recorder does (:mod:`.recorders`).

Example::

    from pathlib import Path
    from contact_viewer.synthetic import BagSpec, write_bag

    truth = write_bag(Path("twig1.bag"), BagSpec(label="twig", width=320, height=240))
    truth.contacts_s  # ~((3.0, 5.5), (9.0, 11.5)): seconds from the bag's first message
"""

from contact_viewer.synthetic.bag import write_bag
from contact_viewer.synthetic.demo import write_demo_bags
from contact_viewer.synthetic.spec import BagSpec, BagTruth

__all__ = ["BagSpec", "BagTruth", "write_bag", "write_demo_bags"]
