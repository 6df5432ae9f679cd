"""contact-viewer: inspect and annotate contact-microphone ROS bags in Rerun.

Data flows one way, and the subpackages follow it::

    bag -> streams -> signals -> segments -> labels -> model -> viewer

``cli`` is a thin shell over these; every step is a plain function that scripts and
notebooks can call too. Importing this package is cheap: heavy libraries (rerun, librosa,
torch) are imported by the modules that need them.
"""

__version__ = "0.1.0"
