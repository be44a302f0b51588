"""Word lists for the phrasings that degrade instead of failing (issue 12): object parts, viewpoint
clauses, surfaces that hold things, and more room nouns. lexicon.py keeps the core tables."""

from __future__ import annotations



def _p(*texts: str) -> list[tuple[str, ...]]:
    return [tuple(t.split()) for t in texts]


#: "the foot of the bed" -> head "bed", part "foot" (the side of the anchor's box it names).
PART_NOUNS = {"foot", "head", "top", "bottom", "end", "corner", "side", "edge", "front", "back", "rear", "base",
              "tip", "door", "surface", "centre", "center", "middle", "face", "underside", "entrance", "rim",
              "headboard", "footboard", "near end", "long side", "short side", "far side", "near side", "arm",
              "armrest", "backrest", "leg", "legs", "handle", "lid", "seat", "knob", "panel", "wheel", "rail",
              "backside", "frontside", "underside", "rear end", "footend", "headend", "start", "beginning"}
#: Parts that keep the "side" after them as one part: "the back side of the sofa" -> part "back".
SIDE_PARTS = {"back", "front", "rear", "top", "bottom", "under"}
#: Words before a part noun, kept as attributes: "the far end", "the left side", "the opposite side".
PART_MODIFIERS = {"far", "near", "deep", "shallow", "left", "right", "opposite", "other", "upper", "lower", "long",
                  "short", "north", "south", "east", "west", "same", "hand", "closest", "nearest", "farthest",
                  "furthest", "very", "exact", "front", "back", "top", "bottom", "inner", "outer", "open", "narrow",
                  "wide", "sharp", "rounded", "round", "main", "whole", "northern", "southern", "eastern", "western",
                  "lefthand", "righthand", "rear", "middle"}
#: Parts that also name a region by themselves; "the middle of the room" stays in(room).
REGION_PARTS = {"centre", "center", "middle"}

#: Heads that hold things: "the shelf with the reagent bottles" -> below(bottles).
SURFACES = {"shelf", "table", "desk", "counter", "trolley", "cart", "tray", "bench", "rack", "worktop", "countertop",
            "stand", "plinth", "windowsill", "sill", "ledge", "island", "bookcase", "bookshelf", "workbench",
            "nightstand", "coffee table", "side table", "dining table"}

#: Viewpoint clauses: "for someone sitting on the sofa", "for a person who lies in it" -> intrinsic.
VIEW_PEOPLE = set(_p("someone", "somebody", "anyone", "anybody", "a person", "the person", "person", "people",
                     "the patient", "patient", "a patient", "the user", "a user", "whoever", "one", "the one",
                     "a guest", "the guest", "a visitor", "the visitor", "a child", "the child", "the player",
                     "the pianist", "the driver", "the operator", "the occupant", "a viewer", "you", "me", "them",
                     "him", "her", "the sitter", "someone else", "a customer", "the customer", "staff"))
VIEW_BE = set(_p("who is", "that is", "who are", "who s", "who", "that", "when", "while", "is", "are", "being"))
VIEW_POSTURES = {"sitting", "seated", "sat", "lying", "laying", "standing", "sits", "lies", "lays", "stands", "sit",
                 "lie", "stand", "facing", "faces", "face", "using", "uses", "use", "working", "works", "playing",
                 "plays", "sleeping", "sleeps", "resting", "looking", "reclining", "leaning", "kneeling", "parked",
                 "driving", "operating"}
VIEW_PREPS = {"on", "in", "at", "behind", "by", "facing", "into", "inside", "before", "with", "from", "against"}
#: "as it faces (the room)", "as the sofa faces", "the way it faces" -> intrinsic.
FACES_WORDS = {"faces", "face", "is facing", "points", "looks"}
#: "how I see it (from here)", "the way I see it", "as you look at it from the doorway" -> relative.
RELATIVE_EXTRA = set(_p(
    "how i see it", "how i see it from here", "how you see it", "how we see it", "the way i see it",
    "the way you see it", "as i look at it", "as you look at it", "when i look at it", "when you look at it",
    "if you are looking at it", "if i am looking at it", "when you are looking at it", "as you are looking at it",
    "looking at it", "if you look at it", "when looking at it", "as i am looking at it", "how i look at it",
    "how you look at it", "as i see them", "seen from where i stand", "from my side", "from where i am sitting",
    "from where i am standing", "from where you are standing", "from where you stand", "from where we are",
    "from where i stand", "from where you are", "how it looks from here", "as it looks from here",
    "as seen from where you are", "as seen from where i am", "as seen from the door", "as you face it",
    "facing it", "as you approach it", "as you come in", "when you come in", "as you walk in", "when facing it",
    "while facing it", "when you face it", "when you are facing it", "if you face it", "facing it from here"))
#: Words after a relative cue that belong to it ("... from where you stand", "... from the doorway").
CUE_TAILS = set(_p("from here", "from where you stand", "from where i stand", "from where you are",
                   "from where i am", "from the doorway", "from the door", "from the entrance", "right now"))

#: Common rooms and areas of homes, offices, hospitals, labs, shops and museums ("go to the cafe" -> in).
MORE_ROOMS = {"cafe", "cafeteria", "canteen", "gallery", "lab", "laboratory", "ward", "department", "suite",
              "warehouse", "classroom", "auditorium", "mezzanine", "atrium", "concourse",
              "kitchenette", "pharmacy", "clinic", "store", "shop", "theatre", "theater", "gym", "library",
              "showroom", "boardroom", "breakroom", "lounge", "nook", "wing", "annex", "vestibule", "courtyard",
              "garden", "stairwell", "restaurant", "ballroom", "spa", "chapel", "cloakroom", "stockroom", "greenhouse",
              "conservatory", "workshop", "aisle"}
#: Nouns a robot user names, protected from spelling correction and used to correct typos in nouns.
MORE_NOUNS = {"wardrobe", "machine", "microwave", "bookshelf", "refrigerator", "washing", "conveyor", "belt",
              "forklift", "pallet", "stretcher", "wheelchair", "microscope", "spectrometer", "autoclave",
              "whiteboard", "projector", "photocopier", "fountain", "sculpture", "skeleton", "portrait", "aquarium",
              "extinguisher", "cylinder", "barrier", "cooler", "dispenser", "cubicle", "elevator", "escalator",
              "staircase", "stairs", "counter", "checkout", "register", "freezer", "dishwasher", "radiator",
              "monitor", "printer", "shredder", "scanner", "vending", "trolley", "curtain", "mattress", "cabinet",
              "cupboard", "drawer", "dresser", "nightstand", "armchair", "ottoman", "bench", "stool", "sofa",
              "couch", "television", "table", "chair", "desk", "window", "door", "shelf", "lamp", "plant", "sink",
              "toilet", "shower", "bathtub", "mirror", "oven", "stove", "fridge", "kettle", "toaster", "piano",
              "bookcase", "seating", "storage", "appliance", "reception", "entrance", "exit", "corridor", "hallway",
              "kitchen", "bedroom", "bathroom", "office", "lobby", "island", "locker", "railing", "balcony",
              "supply", "assembly", "family", "jelly", "lily", "doily", "pantry", "trolley"}

#: Polite frames before a command ("can I ask you to ...", "if you could ...", "pardon me, ...").
MORE_PREAMBLES = _p(
    "if you could", "if you would", "if you can", "if you could please", "if you would please", "can i ask you to",
    "could i ask you to", "may i ask you to", "i would ask you to", "i must ask you to", "pardon me", "pardon",
    "sorry", "sorry to bother you", "if you do not mind me asking", "if you do not mind", "if you would not mind",
    "would you be so kind as to", "would you be so kind and", "be so kind and", "would you kindly", "like",
    "you know", "basically", "okay so", "ok so", "right so", "so yeah", "yeah", "yes", "i was wondering if you could",
    "i wonder if you could", "do me a favour and", "do me a favor and", "can you do me a favour and",
    "would it be possible for you to", "is it possible for you to", "i would appreciate it if you could",
    "it would be great if you could", "would you mind", "if it is not too much trouble", "when you get a chance",
    "when you have a moment", "whenever you are ready", "good morning", "good afternoon", "good evening",
    "i am sorry", "thanks", "thank you", "please could you", "please can you", "please would you",
    "possibly", "perhaps", "maybe", "also", "quickly", "sorry to bother you but", "but could you", "but can you",
    "but would you", "would you mind terribly", "would you happen to know", "do you happen to know",
    "would you be able to", "could you be able to", "are you able to", "would you be so good as to",
    "it would be lovely if you could", "it would be nice if you could", "it would be good if you could",
    "it would help if you could", "might i ask you to", "just wondering", "i was wondering", "quick one", "i am looking for", "i am searching for",
    "we are looking for", "looking for", "i want to find", "i need to find", "i would like to find",
    "i am trying to find", "help me find", "can you help me find", "could you help me find", "i am trying to get to",
    "you", "to", "i want that you", "i would like that you", "i need that you", "i wish that you", "i ask you to",
    "i am asking you to", "so what i need is for you to", "what i need is for you to", "i need you to please", "go ahead",
    "i would like for you to", "i want for you to", "i need", "i would need", "i would love", "i would prefer", "mind", "erm so", "um so", "uh so",
    # non-native "is possible (that) you go ...", "it is possible to go ..."
    "is possible you", "is possible that you", "is possible to", "is possible for you to", "it is possible you",
    "it is possible that you", "it is possible to", "it is possible for you to", "is it possible you",
    "is it possible that you", "possible you", "possible to", "is possible", "it is possible",
    "would you be kind enough to", "could you be kind enough to", "be kind enough to", "i would be grateful if you could",
    "i would be grateful if you would", "i would be very grateful if you could", "we would be grateful if you could")
def request_frame(t, k: int) -> bool:
    """A polite frame of three words or more that ends where the request's verb starts ("it would be great if
    you could", "it is possible to"): the sentence asks, it does not tell (not "i am looking for")."""
    ph = t.match_any(k, MORE_PREAMBLES) or ()
    return len(ph) >= 3 and ph[-1] in ("you", "to", "could", "can", "would", "will")


#: "I'd like you at the window", "I need you over by the shredder": a stative request without a verb.
WANT_YOU = {"like", "need", "want", "love", "prefer"}

#: Apostrophe-free and run-together spellings people type.
MERGED: dict[str, str] = {
    "infront": "in front", "nextto": "next to", "ontop": "on top", "inbetween": "in between", "leftof": "left of",
    "rightof": "right of", "awayfrom": "away from", "tothe": "to the", "ofthe": "of the", "inthe": "in the",
    "onthe": "on the", "closeto": "close to", "whats": "what is", "wheres": "where is", "thats": "that is",
    "theres": "there is", "hows": "how is", "im": "i am", "id": "i would", "dont": "do not", "cant": "can not",
    "pls": "please", "plz": "please", "u": "you", "ur": "your", "abt": "about", "nxt": "next", "bhind": "behind",
    "lets": "let us", "gonna": "going to", "wanna": "want to", "gotta": "got to", "frnt": "front", "rght": "right",
    "th": "the", "thru": "through", "tho": "though", "besidee": "beside", "beetween": "between", "meterss": "meters",
    "approximatley": "approximately", "aprox": "approximately",
    "aproximately": "approximately", "approximatly": "approximately", "rite": "right", "lft": "left", "rt": "right",
    "tword": "toward", "twrds": "towards", "wat": "what", "wht": "what", "wich": "which", "whch": "which",
    "closeby": "close by", "nearto": "near to", "ontopof": "on top of",
    "northeast": "north east", "northwest": "north west", "southeast": "south east", "southwest": "south west",
    "televison": "television", "goto": "go to", "nav": "navigate", "fwd": "forward", "bkwd": "backward", "conf": "conference", "fridg": "fridge", "frige": "fridge", "infornt": "in front", "ahed": "ahead", "behid": "behind",
    "inbetwen": "in between", "twoards": "towards", "tward": "toward", "metters": "meters", "meteres": "meters",
    "rm": "room", "stn": "station", "nxt": "next", "frm": "from", "bthrm": "bathroom",
}

#: "the bed's foot" -> part; "a second", "a moment" name no object; "the second shelf from the top" counts from a
#: side, not from an object.
POSSESSED_PARTS = {"foot", "head", "end", "corner", "edge", "top", "bottom", "base", "tip", "surface", "door"}
TIME_WORDS = {"second", "seconds", "minute", "minutes", "moment", "moments", "sec", "secs", "bit", "while", "hour",
               "hours", "day", "days", "time", "tick", "jiffy", "mo"}
COUNT_FROM = {"top", "bottom", "end", "start", "beginning", "front", "back", "rear", "far end", "near end"}

#: Words that end a noun phrase (noun_phrase.py).
STOP_WORDS = {"and", "or", "but", "then", "of", "with", "that", "which", "who", "whose", "where", "while", "whilst",
               "is", "are", "was", "from", "as", "to", "for", "so", "if", "than", "also", "plus", "please", "thanks",
               "thank", "now", "again", "yet", "there", "here", "yourself", "about", "roughly", "approximately",
               "approx", "circa", "exactly", "precisely", "just", "directly", "slightly", "immediately", "somewhere",
               "relative", "looking", "facing", "when", "be", "being", "stay", "staying", "keeping", "not", "it",
               "its", "them", "me", "you", "my", "your", "our", "us", "the", "a", "an", "this", "these", "those",
               "any", "some", "by", "at", "in", "on", "up", "down", "away", "out", "off", "along", "ahead", "forward",
               "forwards", "backward", "backwards", "upstairs", "downstairs", "over", "under", "i", "we", "he", "she",
               "they", "go", "do", "does", "did", "should", "would", "could", "will", "must", "have", "has", "through",
               "via", "thru", "past", "across", "into", "onto", "outside", "inside", "around", "behind", "beyond",
               "toward", "towards", "until", "till", "because", "while", "opposite", "no", "yours", "mine", "what"}
#: Discourse words of speech that end a noun phrase ("the chair yeah", "the bathroom sorry", "the sink um").
SPEECH_TAILS = {"yeah", "yep", "yes", "sorry", "okay", "ok", "um", "uh", "er", "erm", "hmm", "uhm", "mhm", "cheers",
                "alright", "innit", "eh"}
#: Words that strengthen or soften a place ("straight to", "just left of", "keep well away from").
INTENSIFIERS = set(_p("straight", "directly", "right", "just", "exactly", "immediately", "somewhere", "slightly", "a bit",
                       "bit", "little bit",
                       "a little", "a little bit", "anywhere", "precisely", "squarely", "dead", "way", "kind of",
                       "sort of", "more or less", "still", "also", "then", "now", "again",
                       "well"))     # "keep well away from the bay", "stand well back from the edge"
