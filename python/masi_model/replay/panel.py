"""The text beside the map, the same in every format: the ego's cluster and the approaches."""

from __future__ import annotations

from .records import Picture


def panel_text(pic: Picture, ego_name: str, near_m: float) -> str:
    """The panel of one picture: its cluster, true and predicted relations, the approaches."""
    if pic.ego is None:
        return f"{ego_name} is not in a full window\n(no prediction at this frame)"
    lines = [f"cluster of {pic.ego}: {len(pic.links)} members", " #  member         pred | true"]
    for ln in pic.links:
        d = "" if ln.distance is None else f"  d {ln.distance}"
        lines.append(f"{ln.index:2d}  {ln.member[:14]:<14} {ln.predicted:>4} | {ln.true:<4}{d}")
    if pic.events:
        lines += ["", "predicted approaches:"]
        for ev in pic.events[:6]:
            when = (
                f"< {near_m:g} m in {ev['eta_s']:.1f} s"
                if ev["eta_s"] is not None
                else f"for {ev['for_s']:.1f} s"
            )
            lines.append(f" {ev['agent'][:12]} -> {ev['target'][:12]}: {when}")
        if len(pic.events) > 6:
            lines.append(f" ... and {len(pic.events) - 6} more")
    return "\n".join(lines)


__all__ = ["panel_text"]
