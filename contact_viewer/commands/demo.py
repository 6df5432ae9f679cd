"""``demo``: a synthetic probe bag, opened like ``contact-viewer BAG``; and the model pass
end to end (``demo --model-demo``).

:func:`demo` writes a seeded probe bag (once) and views it: as ``audio_common`` records it
(the default), or as the paper's lab does with ``sounddevice_ros`` (``recorder``).
:func:`model_demo` writes six probe bags and three robot-like bags (once), trains the
``features`` model on the probe bags (:func:`~contact_viewer.commands.train.train`) and
evaluates it on the robot bags
(:func:`~contact_viewer.commands.evaluate.evaluate`), which opens each robot bag with its
predictions beside a summary recording. Nothing is downloaded; the equivalent command lines
are reported so they can be rerun by hand.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Final, Literal

from contact_viewer.commands.evaluate import EvaluateSettings, EvaluationRun, evaluate
from contact_viewer.commands.failure import worst_status
from contact_viewer.commands.progress import Progress
from contact_viewer.commands.settings import BagSettings
from contact_viewer.commands.train import TrainRun, TrainSettings, train
from contact_viewer.commands.view import ViewCommandSettings, ViewerOutput, ViewResult, view_bags
from contact_viewer.units import span_text

#: Robot demo bags have no AudioInfo: what the reader must be told about their audio
#: (Hz, channels, coding), as command-line flags.
ROBOT_AUDIO = ["--audio-rate", "44100", "--audio-channels", "2", "--audio-format", "F32LE"]
#: The recorders ``demo`` can write its bag as.
DemoRecorder = Literal["audio_common", "sounddevice_ros"]
#: The sounddevice_ros demo bag's queue latency and its jitter (ns): each block is published
#: (stamped and received) this long after its last sample.
SOUNDDEVICE_LATENCY_NS: Final = 2_000_000
SOUNDDEVICE_JITTER_NS: Final = 1_000_000
#: How many demo bags ``model_demo`` writes per embodiment.
MODEL_DEMO_BAGS = {"probe": 6, "robot": 3}


@dataclass(frozen=True)
class DemoSettings:
    """What ``demo`` writes and where it shows it.

    Attributes:
        out: folder of the demo bags.
        label: class of the demo prods (``leaf``, ``twig``, ``trunk``).
        seed: random seed of the bags (and of training in :func:`model_demo`).
        output: where the recordings go.
        recorder: ``"audio_common"``: 22050 Hz mono S16LE ``AudioData`` with one AudioInfo
            (``demo_probe_LABEL1.bag``); ``"sounddevice_ros"``: 44.1 kHz stereo float32
            ``sounddevice_ros/AudioData`` in 1024-frame blocks, an AudioInfo with every
            block, stamped when published (``demo_sounddevice_ros_probe_LABEL1.bag``).
    """

    out: Path = Path("contact-viewer-demo")
    label: str = "leaf"
    seed: int = 0
    output: ViewerOutput = field(default_factory=ViewerOutput)
    recorder: DemoRecorder = "audio_common"


def demo(settings: DemoSettings | None = None, progress: Progress | None = None
         ) -> ViewResult:
    """Write the demo probe bag (unless it exists) and view it with every reading and
    segmentation option at its default."""
    from contact_viewer.synthetic import BagSpec, write_bag

    settings = settings or DemoSettings()
    progress = progress or Progress()
    out = Path(settings.out)
    out.mkdir(parents=True, exist_ok=True)
    if settings.recorder == "audio_common":
        bag = out / f"demo_probe_{settings.label}1.bag"
        spec = BagSpec(label=settings.label, seed=settings.seed, width=320, height=240)
    else:
        bag = out / f"demo_{settings.recorder}_probe_{settings.label}1.bag"
        spec = BagSpec.for_recorder(settings.recorder, label=settings.label, seed=settings.seed,
                                    width=320, height=240,
                                    audio_latency_ns=SOUNDDEVICE_LATENCY_NS,
                                    audio_jitter_ns=SOUNDDEVICE_JITTER_NS)
    if not bag.exists():
        truth = write_bag(bag, spec)
        progress.note(f"wrote {truth.path} (contacts at "
                      + ", ".join(span_text(a, b) for a, b in truth.contacts_s) + ")")
    return view_bags([bag], ViewCommandSettings(output=settings.output), progress)


@dataclass(frozen=True)
class ModelDemoSettings:
    """What ``demo --model-demo`` needs.

    Attributes:
        out: the demo folder; the bags, model and report go to ``out/model-demo``.
        seed: seed of the bags and of training.
        config: a TOML config file for training and evaluation (e.g. the
            ``contact-viewer.toml`` written with the bags: each bag denoised against its
            embodiment's noise reference), or None.
        viewer: open the robot bags with their predictions (False: the evaluation only;
            ``output`` is then ignored).
        output: where the recordings go.
    """

    out: Path = Path("contact-viewer-demo")
    seed: int = 0
    config: Path | None = None
    viewer: bool = True
    output: ViewerOutput = field(default_factory=ViewerOutput)


@dataclass
class ModelDemoRun:
    """What ``demo --model-demo`` did: the bags, the training run and the evaluation."""

    probe: list[Path]
    robot: list[Path]
    training: TrainRun
    evaluation: EvaluationRun

    @property
    def exit_status(self) -> int:
        return max(worst_status(self.training.failures), self.evaluation.exit_status)


def model_demo(settings: ModelDemoSettings | None = None, progress: Progress | None = None
               ) -> ModelDemoRun:
    """Write the demo bags (once), train on the probe bags, evaluate on the robot bags.

    Raises:
        ModelError: the ``model`` extra is not installed (before any bag is written).
        ContactViewerError: training or evaluation failed as a whole.
    """
    from contact_viewer.config import load_config
    from contact_viewer.model.base import require_model_extra
    from contact_viewer.synthetic import write_demo_bags
    from contact_viewer.synthetic.demo import DEMO_CONFIG

    settings = settings or ModelDemoSettings()
    progress = progress or Progress()
    require_model_extra("training")  # before writing any bag
    folder = Path(settings.out) / "model-demo"
    probe = [folder / f"demo_probe_{c}{n}.bag" for n in (1, 2) for c in ("leaf", "twig", "trunk")]
    robot = [folder / f"demo_robot_{c}1.bag" for c in ("leaf", "twig", "trunk")]
    if not all(p.exists() for p in probe + robot):
        truths = write_demo_bags(folder, probe=MODEL_DEMO_BAGS["probe"],
                                 robot=MODEL_DEMO_BAGS["robot"], seed=settings.seed,
                                 width=160, height=120, overwrite=True)
        progress.note(f"wrote {len(truths)} demo bags into {folder}, with the noise "
                      f"references and {folder / DEMO_CONFIG} (rerun with --config to "
                      "denoise against them)")
    session = BagSettings.from_config(load_config(settings.config))
    robot_session = replace(session, read=replace(session.read, audio_rate=44100,
                                                  audio_channels=2, audio_format="F32LE"))
    model_dir = folder / "model"
    report_dir = folder / "report"
    config_flags = ["--config", str(settings.config)] if settings.config is not None else []

    progress.note("$ contact-viewer " + shlex.join(
        ["train", *map(str, probe), "--kind", "features", "--out", str(model_dir), "--seed",
         str(settings.seed), *config_flags]))
    training = train(probe, TrainSettings(kind="features", out=model_dir, session=session,
                                          seed=settings.seed), progress)
    progress.note(training.text)
    progress.note(f"saved {model_dir} (open predictions with: contact-viewer BAG --model "
                  f"{model_dir})")

    progress.note("$ contact-viewer " + shlex.join(
        ["evaluate", *map(str, robot), "--model", str(model_dir), *ROBOT_AUDIO, "--out",
         str(report_dir), "--blueprint", settings.output.blueprint, *config_flags,
         *_output_flags(settings)]))
    output = settings.output if settings.viewer else ViewerOutput()
    evaluation = evaluate(robot, EvaluateSettings(model=model_dir, session=robot_session,
                                                  out=report_dir, viewer=settings.viewer,
                                                  output=output), progress)
    return ModelDemoRun(probe=probe, robot=robot, training=training, evaluation=evaluation)


def _output_flags(settings: ModelDemoSettings) -> list[str]:
    """The output as ``evaluate`` flags (for the command line shown)."""
    out = settings.output
    flags: list[str] = []
    if not settings.viewer:
        flags = ["--no-viewer"]
    elif out.save is not None:
        flags = ["--save", str(out.save)]
    elif out.serve:
        flags = ["--serve", "--bind", out.bind, "--port", str(out.port), "--web-port",
                 str(out.web_port)]
    elif out.connect:
        flags = ["--connect", out.connect]
    if out.raw_images:
        flags.append("--raw-images")
    return flags
