"""Decoded streams of a bag: audio, camera frames, force-torque, as numpy arrays with int64 ns times."""

from contact_viewer.streams.types import AudioStream, BagData, ImageFrame, WrenchStream

__all__ = ["AudioStream", "BagData", "ImageFrame", "WrenchStream"]
