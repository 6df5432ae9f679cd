"""The Markdown of the viewer's info panel."""

from __future__ import annotations

from collections.abc import Sequence

from contact_viewer.segments.segment import Segment
from contact_viewer.session.analysis import Analysis, ForceCheck
from contact_viewer.streams.summary import bag_summary
from contact_viewer.streams.types import BagData


def info_markdown(data: BagData, analysis: Analysis, segments: Sequence[Segment],
                  force: ForceCheck | None = None, model: str | None = None) -> str:
    """File, topics, rates, roles, audio format, parameters, intervals and warnings; the
    model whose predictions the recording shows when ``model`` names it."""
    s = bag_summary(data, analysis.label)
    out = [f"# {data.path.name}", "", f"`{data.path}`", "",
           f"**duration** {s['duration_s']:.2f} s · **class** {analysis.label} · "
           f"**embodiment** {analysis.embodiment}", *(["", f"**model** {model}"] if model else []),
           "", "| topic | type | count | rate (Hz) |",
           "|---|---|---:|---:|"]
    out += [f"| `{t['topic']}` | {t['type']} | {t['count']} | {t['rate_hz']:.2f} |"
            for t in s["topics"]]
    out += ["", "**roles** " + ", ".join(f"{k}: `{v}`" for k, v in s["roles"].items())]
    if s["audio"]:
        a = s["audio"]
        out.append(f"\n**audio** {a['format']}, {a['sample_rate']} Hz, {a['channels']} ch, "
                   f"{a['duration_s']:.2f} s, from {a['recorder']} ({a['clock']} clock, stamp "
                   f"{a['stamp']})")
    seg = analysis.segmentation
    if seg is not None:
        out += ["", "## segmentation", "", "| parameter | value |", "|---|---:|"]
        out += [f"| {k} | {v:g} |" for k, v in seg.params.to_dict().items()]
        out += [f"| F_noise | {seg.f_noise:.4g} |", f"| F_signal | {seg.f_signal:.4g} |",
                f"| T_contact | {seg.t_contact:.4g} |", f"| T_non-contact | {seg.t_non_contact:.4g} |",
                f"| denoise | {analysis.denoise_text} |"]
    contact_s = sum(x.duration_s for x in segments if x.contact)
    out += ["", f"**intervals** {len(segments)} ({sum(x.contact for x in segments)} contact, "
                f"{contact_s:.2f} s of contact)"]
    if force is not None:
        d = force.disagreement
        out.append(f"\n**force check** {len(force.intervals)} force contacts; audio and force "
                   f"disagree for {d.seconds:.2f} s ({100 * d.fraction:.1f} % of the bag)")
    warnings = list(data.warnings) + analysis.warnings
    if warnings:
        out += ["", "## warnings", ""] + [f"- {w}" for w in warnings]
    return "\n".join(out)
