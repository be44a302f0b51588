"""Phrasings for the generated queries: distances with units, directions with frame cues,
referents with attributes and relations, and many sentence frames (commands, questions,
politeness, hedges). Every choice is drawn from the caller's numpy Generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FT, INCH, YD = 0.3048, 0.0254, 0.9144
WORDS = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five", 6: "six", 7: "seven", 8: "eight", 9: "nine",
         10: "ten", 11: "eleven", 12: "twelve"}
HEDGES = ("about", "roughly", "approximately", "around", "some", "maybe")


@dataclass(frozen=True)
class Dist:
    meters: float
    text: str
    hedged: bool = False
    style: str = "m"


def pick(rng: np.random.Generator, seq):
    return seq[int(rng.integers(len(seq)))]


def _meters(rng: np.random.Generator, v: float) -> str:
    num = f"{v:g}"
    unit = pick(rng, ("m", "m", "meters", "metres", "meter" if v == 1 else "meters"))
    if unit == "m" and rng.random() < 0.3:
        return f"{num}m"
    return f"{num} {unit}"


_WORD_METERS = {0.5: ("half a meter", "half a metre", "0.5 meters"), 1.0: ("one meter", "a meter", "a metre", "one metre"),
                1.5: ("a meter and a half", "one and a half meters", "one point five meters", "1 and a half meters"),
                2.0: ("two meters", "two metres", "a couple of meters"), 2.5: ("two and a half meters", "two point five meters"),
                3.0: ("three meters", "three metres"), 4.0: ("four meters",), 3.5: ("three and a half meters",)}


def distance(rng: np.random.Generator, lo: float = 0.5, hi: float = 4.0, style: str | None = None) -> Dist:
    """A distance in [lo, hi] m said one of many ways; `meters` is the exact value in metres."""
    styles = ("m", "m", "m", "words", "words", "cm", "ft", "ft", "in", "yd", "mm", "hedge")
    for _ in range(50):
        st = style or pick(rng, styles)
        if st == "m":
            v = float(pick(rng, (0.5, 0.75, 0.8, 1.0, 1.2, 1.25, 1.5, 1.8, 2.0, 2.5, 3.0, 3.5, 4.0)))
            d = Dist(v, _meters(rng, v), False, st)
        elif st == "words":
            v = float(pick(rng, list(_WORD_METERS)))
            d = Dist(v, pick(rng, _WORD_METERS[v]), False, st)
        elif st == "cm":
            n = int(pick(rng, (50, 60, 75, 80, 90, 120, 150, 180, 200, 250, 300)))
            d = Dist(n / 100.0, f"{n} {pick(rng, ('cm', 'cm', 'centimeters', 'centimetres'))}", False, st)
        elif st == "mm":
            n = int(pick(rng, (500, 800, 1200, 1500, 2000)))
            d = Dist(n / 1000.0, f"{n} {pick(rng, ('mm', 'millimeters'))}", False, st)
        elif st == "ft":
            n = int(rng.integers(2, 13))
            word = WORDS[n] if rng.random() < 0.4 else str(n)
            d = Dist(n * FT, f"{word} {pick(rng, ('feet', 'feet', 'ft', 'foot' if n == 1 else 'feet'))}", False, st)
        elif st == "in":
            n = int(pick(rng, (24, 30, 36, 40, 48, 60, 72)))
            d = Dist(n * INCH, f"{n} inches", False, st)
        elif st == "yd":
            n = int(rng.integers(1, 5))
            word = pick(rng, ("a", "one")) if n == 1 else (WORDS[n] if rng.random() < 0.5 else str(n))
            d = Dist(n * YD, f"{word} {'yard' if n == 1 else 'yards'}", False, st)
        else:
            inner = distance(rng, lo, hi, pick(rng, ("m", "words", "ft", "cm")))
            if inner.text.startswith("a couple"):
                continue
            txt = f"{pick(rng, HEDGES)} {inner.text}" if rng.random() < 0.8 else f"{inner.text} or so"
            d = Dist(inner.meters, txt, True, "hedge")
        if lo - 1e-9 <= d.meters <= hi + 1e-9:
            return d
    return Dist(2.0, "2 m")


# ---------------------------------------------------------------------- directions
DIR_WORDS = {"left_of": "left", "right_of": "right"}


def direction(rng: np.random.Generator, pred: str, np_text: str, head: str, cue: str | None = None) -> str:
    """'to the left of the sofa' and friends; cue "relative" / "intrinsic" adds a frame cue."""
    if pred in DIR_WORDS:
        w = DIR_WORDS[pred]
        if cue == "intrinsic":
            poss = np_text if rng.random() < 0.5 else f"the {head}"
            return pick(rng, (f"to {poss}'s {w}", f"on {poss}'s {w} side", f"to {poss}'s own {w}",
                              f"to the {w} of {np_text}, from the {head}'s point of view",
                              f"to the {w} of {np_text} from its own perspective",
                              f"on the {w} side of {np_text} as seen from the {head}"))
        base = pick(rng, (f"to the {w} of {np_text}", f"{w} of {np_text}", f"on the {w} side of {np_text}",
                          f"to the {w} of {np_text}", f"on the {w} of {np_text}", f"to the {w}-hand side of {np_text}"))
    elif pred == "in_front_of":
        if cue == "intrinsic":
            return pick(rng, (f"in front of {np_text}, from the {head}'s point of view",
                              f"in front of {np_text} as seen from the {head} itself",
                              f"in front of {np_text} from its own perspective"))
        base = pick(rng, (f"in front of {np_text}", f"in front of {np_text}", f"to the front of {np_text}",
                          f"out in front of {np_text}"))
    elif pred == "behind":
        if cue == "intrinsic":
            return pick(rng, (f"behind {np_text}, from the {head}'s point of view", f"behind {np_text} as seen from the {head} itself",
                              f"behind {np_text} from its own perspective"))
        base = pick(rng, (f"behind {np_text}", f"behind {np_text}", f"in back of {np_text}", f"to the rear of {np_text}",
                          f"at the back of {np_text}"))
    elif pred in ("north_of", "south_of", "east_of", "west_of"):
        w = pred.split("_")[0]
        base = pick(rng, (f"{w} of {np_text}", f"to the {w} of {np_text}", f"due {w} of {np_text}"))
    else:
        raise ValueError(pred)
    if cue == "relative":
        return base + pick(rng, (" from my view", ", from my point of view", " as I see it", " from where I am",
                                 ", from my perspective", " from here", " from where I'm standing", " as seen from me"))
    return base


# ---------------------------------------------------------------------- sentence frames
PRE = ("", "", "", "", "please ", "could you ", "can you ", "would you please ", "hey robot, ", "robot, ", "ok, ",
       "I need you to ", "I want you to ", "kindly ", "now ", "alright, ")
POST = ("", "", "", "", " please", ", thanks", ".", "!", " now", ", thank you")
VERBS = ("go", "go", "move", "drive", "head", "navigate", "walk", "get", "roll", "take me", "come",
         "position yourself", "park", "stop", "go and wait")
STATIC = ("position yourself", "park", "stop", "go and wait")
TO_SPOT = ("", "", "", "to a spot ", "to the spot ", "to a point ", "to the place ", "to a position ")
QUESTIONS = ("where is {loc}?", "where's {loc}?", "where is the point {loc}?", "where's the spot {loc}?",
             "what is the location {loc}?", "where would {loc} be?", "can you find the spot {loc}?",
             "show me the point {loc}", "find the spot {loc}", "locate the position {loc}", "where exactly is {loc}?")
#: First words of a location phrase without a distance in front ("to the left of ...").
BARE_STARTS = frozenset({"to", "on", "in", "at", "behind", "left", "right", "out", "north", "south", "east", "west",
                         "due", "between", "halfway", "midway"})
OO = ("what object is {loc}?", "which object is {loc}?", "what is {loc}?", "what's {loc}?",
      "which thing is {loc}?", "what do you see {loc}?", "what item is {loc}?", "what piece of furniture is {loc}?",
      "tell me which object is {loc}", "which object can be found {loc}?", "name the object {loc}",
      "what's located {loc}?")


def _cap(s: str) -> str:
    return s[:1].upper() + s[1:] if s else s


def polite(rng: np.random.Generator, text: str) -> str:
    """A politeness prefix for a command (never for a question or a sentence opening with a place)."""
    if text.endswith("?") or text.startswith(("where", "what", "which", "in the")):
        return text
    return pick(rng, PRE) + text


def command(rng: np.random.Generator, loc: str, allow_spot: bool = True, noun: bool = False) -> tuple[str, str]:
    """(text, form) for an object-to-world location phrase: a command or a question.
    `noun`: the phrase names a place ("the middle between ..."): 'go to <it>', 'where is <it>?'."""
    if rng.random() < 0.3:
        if noun:
            forms = ("where is {loc}?", "where's {loc}?", "can you find {loc}?", "show me {loc}")
        elif loc.split()[0] in BARE_STARTS:  # "where is to the left of ...?" needs a noun: "where is the spot ..."
            forms = tuple(f for f in QUESTIONS if "{loc}" in f and not f.startswith(("where is {", "where's {",
                                                                                   "where would", "where exactly")))
        else:
            forms = QUESTIONS
        q = pick(rng, forms).format(loc=loc)
        return (_cap(q) if rng.random() < 0.5 else q), "question"
    verb = pick(rng, VERBS)
    while verb in STATIC and (loc.startswith("to ") or noun):
        verb = pick(rng, VERBS)
    spot = "to " if noun else (pick(rng, TO_SPOT) if allow_spot and verb not in STATIC else "")
    pre, post = pick(rng, PRE), pick(rng, POST)
    if "please" in pre and "please" in post:
        post = ""
    text = f"{pre}{verb} {spot}{loc}{post}"
    if text.startswith(("could you", "can you", "would you")) and text[-1] not in "?.!":
        text += "?"
    return (_cap(text) if rng.random() < 0.4 else text), "command"


def object_question(rng: np.random.Generator, loc: str) -> str:
    q = pick(rng, OO).format(loc=loc)
    return _cap(q) if rng.random() < 0.5 else q


def located(rng: np.random.Generator, dist: Dist | None, dirphrase: str) -> str:
    """'2 m to the left of the sofa' / 'to the left of the sofa, 2 m away' / 'to the left of the sofa'."""
    if dist is None:
        return dirphrase
    r = rng.random()
    if r < 0.8:
        return f"{dist.text} {dirphrase}"
    return f"{dirphrase}, {dist.text} away" if r < 0.93 else f"{dirphrase} at a distance of {dist.text}"


def between(rng: np.random.Generator, a: str, b: str) -> tuple[str, bool]:
    """(phrase, whether a command needs 'to' before it: 'go to the middle between ...')."""
    return pick(rng, ((f"between {a} and {b}", False), (f"in between {a} and {b}", False),
                      (f"halfway between {a} and {b}", False), (f"the middle between {a} and {b}", True),
                      (f"midway between {a} and {b}", False), (f"the spot between {a} and {b}", True),
                      (f"right between {a} and {b}", False), (f"the midpoint between {a} and {b}", True)))


def near(rng: np.random.Generator, a: str) -> str:
    return pick(rng, (f"near {a}", f"next to {a}", f"close to {a}", f"beside {a}", f"by {a}", f"near to {a}",
                      f"close by {a}", f"right next to {a}"))


NEAR_CMDS = ("go {p}", "move {p}", "wait {p}", "stand {p}", "park {p}", "get {p}", "go and stand {p}", "drive {p}",
             "where is a spot {p}?", "find a place {p}", "take me somewhere {p}")
GOTO = ("take me to {a}", "go to {a}", "navigate to {a}", "head over to {a}", "drive to {a}")
AT_DIST = ("go {d} from {a}", "stay {d} away from {a}", "stop {d} from {a}", "where is a point {d} away from {a}?",
           "keep {d} away from {a}", "wait {d} from {a}", "move to {d} from {a}")
VERT = {"above": ("above", "above", "directly above", "over", "right above"),
        "below": ("below", "beneath", "under", "directly below")}
VERT_FRAMES = ("where is the point {loc}?", "{loc}", "go to the point {loc}", "what's the position {loc}?",
               "mark the spot {loc}", "where is {loc}?", "locate the point {loc}")


def referent(rng: np.random.Generator, name: str, color: str | None = None, relation: str | None = None) -> str:
    """'the red chair next to the desk' (det + colour + name + relation)."""
    det = pick(rng, ("the", "the", "the", "the", "that")) if color is None else "the"
    words = [det] + ([color] if color else []) + [name]
    s = " ".join(words)
    return f"{s} {relation}" if relation else s


def relation_near(rng: np.random.Generator, ref: str) -> tuple[str, str]:
    """('next to the desk', predicate expected in the anchor's relations)."""
    w = pick(rng, ("next to", "near", "beside", "by", "close to", "nearest to", "right by", "that is next to"))
    return f"{w} {ref}", "near"


def relation_room(rng: np.random.Generator, room: str) -> str:
    return pick(rng, (f"in the {room}", f"in the {room}", f"that's in the {room}", f"inside the {room}",
                      f"over in the {room}"))


def display_name(rng: np.random.Generator, name: str) -> str:
    """Surface form of an object name ('TV' for 'tv' now and then)."""
    if name == "tv" and rng.random() < 0.5:
        return "TV"
    return name
