"""What the terminal console prints for a reply (pure, no I/O): the grounding node's result with its
clauses, anchor, goal and question (`result_lines`), one option of a question (`option_text`), the
drive's progress (`drive_line`) and what the recogniser heard (`recognition_lines`).
"""

from __future__ import annotations

from typing import Any

from mapg_robot.grounding.options import option_words


def _ref(r: dict[str, Any] | None) -> str:
    if not r:
        return "-"
    s = " ".join([*r.get("attributes", []), r.get("head", "?")])
    for rel in r.get("relations", []):
        s += f" [{rel.get('predicate')} {_ref(rel.get('anchor'))}]"
    return s


def clause_lines(clauses: list[dict[str, Any]]) -> list[str]:
    """One line per clause: "right_of(fridge, 2 m, frame auto)"."""
    out = []
    for c in clauses:
        args = [_ref(c.get("anchor"))]
        if c.get("anchor2"):
            args.append(_ref(c["anchor2"]))
        if c.get("distance_m") is not None:
            args.append(f"{c['distance_m']:.3g} m" + (" (about)" if c.get("hedged") else ""))
        args.append(f"frame {c.get('frame')}")
        out.append(f"  clause: {c.get('predicate')}({', '.join(args)})")
    return out


def result_lines(doc: dict[str, Any]) -> list[str]:
    """The grounding node's reply (mapg-grounding-result/1) as lines for the operator."""
    status = doc.get("status", "?")
    lines = [f"status: {status}" + (f" - {doc['message']}" if doc.get("message") else "")]
    lines += clause_lines(doc.get("clauses") or [])
    a = doc.get("anchor")
    if isinstance(a, dict):
        why = f" (p={a['probability']:.2f})" if isinstance(a.get("probability"), (int, float)) else ""
        lines.append(f"  anchor: {a.get('label', '?')} {a.get('id', '')}{why}".rstrip())
    nav = doc.get("nav_pose")
    if nav:
        lines.append(f"  goal: nav pose x={nav[0]:.2f} y={nav[1]:.2f} yaw={nav[2]:.2f} (map, m/rad)")
    elif doc.get("goal_xyz"):
        g = doc["goal_xyz"]
        lines.append(f"  goal: ({g[0]:.2f}, {g[1]:.2f}, {g[2]:.2f}) m in map")
    if doc.get("nav_reason") and not nav:
        lines.append(f"  nav pose: none ({doc['nav_reason']})")
    if doc.get("clarification"):
        lines.append(f"  question: {doc['clarification']}")
        opts = doc.get("options") or []
        for i, opt in enumerate(opts, 1):
            lines.append(f"    {i}. {option_text(opt)}")
        if any(o.get("says") for o in opts if isinstance(o, dict)):
            lines.append(f"  answer yes or no (or 1-{len(opts)}), or type a new command")
        elif opts:
            lines.append(f"  answer with its number (1-{len(opts)}), or type a new command")
    for w in doc.get("warnings") or []:  # "I ignored: ...", metric or frame caveats
        lines.append(f"  note: {w}")
    if status == "error" and doc.get("error") and doc.get("error") != doc.get("message"):
        lines.append(f"  error: {doc['error']}")
    return lines


def drive_line(st: Any) -> str | None:
    """One line for a mapg-control-state/1 record (our control node's or the Nav2 bridge's), None when idle."""
    if not isinstance(st, dict) or st.get("status") in (None, "idle"):
        return None
    who = "Nav2" if st.get("source") == "nav2" else "drive"
    parts = [f"{who}: {st['status']}"]
    p = st.get("progress")
    if isinstance(p, (int, float)):
        parts.append(f"{100 * p:.0f} %")
    left = (st.get("nav2") or {}).get("distance_remaining_m")
    if isinstance(left, (int, float)):
        parts.append(f"{left:.1f} m to go")
    if st.get("reason"):
        parts.append(str(st["reason"]))
    return ", ".join(parts)


def option_text(opt: Any) -> str:
    """How an option of a question reads: "the black one", "relative frame (x=0.97, y=7.92)", "armchair"."""
    if not isinstance(opt, dict):
        return str(opt)
    if opt.get("frame"):
        g = opt.get("goal_xyz")
        view = {"relative": "from your view", "intrinsic": "from its own front"}.get(opt["frame"], opt["frame"])
        return f"{view} ({opt['frame']} frame" + (f", goal x={g[0]:.2f} y={g[1]:.2f})" if g else ")")
    return option_words(opt)


def recognition_lines(rec: Any) -> list[str]:
    if not rec.accepted:
        return [f"heard: {rec.text or '(nothing)'} - {rec.reason}"]
    alts = f"  (or: {'; '.join(rec.alternatives)})" if rec.alternatives else ""
    ask = ", not sure: asks to confirm" if getattr(rec, "decision", "") == "confirm" else ""
    return [f"heard: \"{rec.text}\" (confidence {rec.confidence:.2f}{ask}, {rec.latency_s:.2f} s){alts}"]
