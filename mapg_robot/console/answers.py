"""A clarification answered as a rewritten command: the fallback for a grounding node without answers.

ConsoleClient.answer (mapg-clarification-answer/1: the question's id and the option's id) is the
first-class way; a reply without a `clarification_id` comes from an older node, and the consoles
answer it by sending the command again with the chosen option written into it.
"""

from __future__ import annotations

from typing import Any

from mapg_robot.errors import MapgError


def answer_command(result: dict[str, Any], option: dict[str, Any]) -> str:
    """The command that answers a clarification with one of its `options` (as the reply lists them).

    The fallback for a reply without a `clarification_id` (a grounding node older than
    mapg-clarification-answer/1): `ConsoleClient.answer` is the first-class way.

    "go to the left of the chair" + {"description": "the black one"} -> "go to the left of the black
    chair"; a frame option appends the cue the Orchestrator reads ("from the X's point of view" =
    intrinsic, "as I see it" = relative); an absent anchor's near miss replaces the noun.
    """
    query = str(result.get("query") or "")
    clauses = result.get("clauses") or []
    subject = str((result.get("clarification_subject") or "clauses[0].anchor"))
    try:
        idx = int(subject.split("[", 1)[1].split("]", 1)[0])
    except (IndexError, ValueError):
        idx = 0
    clause = clauses[idx] if idx < len(clauses) else (clauses[0] if clauses else {})
    anchor = (clause.get("anchor2") if subject.endswith("anchor2") else clause.get("anchor")) or {}
    text, head = str(anchor.get("text") or ""), str(anchor.get("head") or "")
    if "frame" in option:
        cue = f"from the {head}'s point of view" if option["frame"] == "intrinsic" else "as I see it"
        return f"{query.rstrip(' ?.!')}, {cue}"
    if option.get("description") and head:
        words = str(option["description"]).split()
        new = " ".join(head if w == "one" else w for w in words)
        if head not in new:  # "the one in the kitchen": keep the noun
            new = f"the {head} {' '.join(words[2:])}" if words[:2] == ["the", "one"] else f"{text} ({new})"
    elif option.get("label") and head:
        new = text.replace(head, str(option["label"]).replace("_", " "))
    else:
        raise MapgError("this clarification option carries nothing to answer with")
    if text and text.lower() in query.lower():
        start = query.lower().index(text.lower())
        return query[:start] + new + query[start + len(text):]
    return f"{query.rstrip(' ?.!')} ({new})"
