"""The words a prompt can use: scene types, object kinds, styles; and the reader that turns a prompt into them.

The reader (``parse_prompt``): the tables' own words and phrases first, then WordNet (words.py) for
any other noun -- plurals to their base form, synonyms and hypernyms to the nearest kind or scene type
the generator builds, or a report that it cannot; numbers and quantifiers before a noun are its count
("two chairs", "a few trees"); "no" / "without" remove what follows (up to a preposition or a comma),
a category word removes all its kinds ("no furniture"); "empty" / "bare" add nothing unasked. The scene
type comes from every place word in the prompt, an outdoor one winning a tie, outdoor words (sky, sun)
deciding when no place is named. Unknown words are noted, never an error.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass, field

from .wordnet import WordNetMissing

SCENE_TYPES: dict[str, dict] = {
    # indoor: room size ranges (width, depth, height); outdoor: ground kind
    "living_room": {"indoor": True, "words": ["living", "lounge", "den", "cozy", "sitting"],
                    "defaults": ["sofa", "coffee_table", "armchair", "lamp", "plant", "tv", "rug", "shelf", "painting"]},
    "bedroom": {"indoor": True, "words": ["bedroom", "bedchamber", "dorm"],
                "defaults": ["bed", "nightstand", "wardrobe", "table_lamp", "rug", "plant", "painting", "chair"]},
    "kitchen": {"indoor": True, "words": ["kitchen", "cafe", "diner"],
                "defaults": ["counter", "fridge", "stove", "table", "chair", "stool", "plant", "vase"]},
    "office": {"indoor": True, "words": ["office", "study", "workspace", "library", "studio"],
               "defaults": ["desk", "chair", "shelf", "lamp", "plant", "painting", "armchair", "crate"]},
    "street": {"indoor": False, "words": ["street", "city", "plaza", "town", "square", "downtown", "urban", "alley"],
               "defaults": ["house", "tower", "car", "street_lamp", "bench", "tree", "hydrant", "trash_can", "fountain", "mailbox"]},
    "forest": {"indoor": False, "words": ["forest", "woods", "woodland", "jungle", "grove", "park", "garden", "meadow"],
               "defaults": ["pine", "tree", "bush", "rock", "tent", "bench", "fence"]},
    "beach": {"indoor": False, "words": ["beach", "coast", "shore", "seaside", "ocean", "sea", "island", "harbor", "lake"],
              "defaults": ["palm", "umbrella", "boat", "rock", "crate", "bench"]},
    "mountains": {"indoor": False, "words": ["mountain", "mountains", "alpine", "valley", "hills", "canyon", "cliff"],
                  "defaults": ["pine", "rock", "tent", "fence", "bush", "house"]},
    "desert": {"indoor": False, "words": ["desert", "dunes", "sahara", "oasis", "mesa"],
               "defaults": ["cactus", "rock", "tent", "barrel", "palm", "crate"]},
    "snowy_village": {"indoor": False, "words": ["village", "snowy", "winter", "christmas", "arctic"],
                      "defaults": ["house", "pine", "snowman", "fence", "street_lamp", "bench", "barrel"]},
}
DEFAULT_SCENE = "living_room"
SCENE_TYPES.update({
    # outdoor, added for prompts WordNet reads as these (patio, porch, courtyard; salt flat, prairie, field)
    "terrace": {"indoor": False, "words": ["terrace", "terraces"],
                "defaults": ["table", "chair", "chair", "plant", "umbrella", "bench", "plant", "fence", "house"]},
    "plain": {"indoor": False, "words": ["plain", "plains"], "defaults": ["rock", "bush", "tree", "fence", "tent", "rock"]},
})

OBJECT_WORDS: dict[str, list[str]] = {
    "sofa": ["sofa", "sofas", "couch", "couches", "settee"], "armchair": ["armchair", "armchairs"],
    "chair": ["chair", "chairs", "seat"], "table": ["table", "tables", "dining"], "coffee_table": ["coffee"],
    "desk": ["desk", "desks", "workbench"], "lamp": ["lamp", "lamps", "light", "lights"], "table_lamp": ["nightlight"],
    "bed": ["bed", "beds"], "nightstand": ["nightstand", "bedside"], "shelf": ["shelf", "shelves", "bookshelf", "bookcase", "books"],
    "wardrobe": ["wardrobe", "closet", "cupboard", "dresser"], "plant": ["plant", "plants", "houseplant", "ficus"],
    "tv": ["tv", "television", "screen"], "rug": ["rug", "carpet", "mat"], "counter": ["counter", "cabinets", "cabinet"],
    "fridge": ["fridge", "refrigerator"], "stove": ["stove", "oven", "cooker"], "stool": ["stool", "stools"],
    "vase": ["vase", "flowers", "pot"], "painting": ["painting", "paintings", "picture", "art", "poster"],
    "tree": ["tree", "trees", "oak", "maple"], "pine": ["pine", "pines", "fir", "conifer", "spruce"],
    "palm": ["palm", "palms"], "bush": ["bush", "bushes", "shrub", "shrubs", "hedge"], "rock": ["rock", "rocks", "boulder", "boulders", "stone", "stones"],
    "bench": ["bench", "benches"], "car": ["car", "cars", "vehicle", "taxi"], "house": ["house", "houses", "cottage", "cabin", "building", "buildings", "hut"],
    "tower": ["tower", "towers", "lighthouse", "skyscraper", "castle"], "fence": ["fence", "fences", "railing"],
    "boat": ["boat", "boats", "sailboat", "ship"], "street_lamp": ["streetlight", "streetlamp", "lamppost", "lanterns", "lantern"],
    "hydrant": ["hydrant"], "trash_can": ["trash", "bin", "garbage"], "umbrella": ["umbrella", "umbrellas", "parasol"],
    "cactus": ["cactus", "cacti"], "snowman": ["snowman", "snowmen"], "tent": ["tent", "tents", "camp", "campsite", "camping"],
    "barrel": ["barrel", "barrels"], "crate": ["crate", "crates", "box", "boxes"], "fountain": ["fountain"],
    "mailbox": ["mailbox", "postbox"], "statue": ["statue", "sculpture", "monument"],
}
KINDS_ALL = tuple(OBJECT_WORDS)

STYLES: dict[str, list[str]] = {
    "noon": ["noon", "midday", "sunny", "bright", "day", "daytime", "summer", "clear"],
    "morning": ["morning", "dawn", "sunrise"],
    "sunset": ["sunset", "dusk", "evening", "golden", "twilight"],
    "night": ["night", "nighttime", "midnight", "dark", "moonlit", "starry"],
    "foggy": ["foggy", "fog", "misty", "mist", "hazy"],
    "snowy": ["snowy", "snow", "snowing", "frozen", "icy", "winter"],
    "neon": ["neon", "cyberpunk", "synthwave"],
    "overcast": ["overcast", "cloudy", "rainy", "rain", "gloomy", "grey", "gray"],
    "warm": ["cozy", "warm", "rustic", "autumn", "wooden"],
    "modern": ["modern", "minimal", "minimalist", "scandinavian", "white", "clean"],
}

# camera-height phrases (word sequences) -> height class; the sampled range per class is the layout's business
CAMERA_PHRASES: dict[str, list[tuple[str, ...]]] = {
    "low": [("low", "angle"), ("child", "s", "view"), ("from", "the", "floor"), ("seated",), ("low",)],
    "standing": [("eye", "level"), ("standing",)],
    "elevated": [("from", "a", "balcony"), ("from", "the", "balcony"), ("bird", "s", "eye"), ("from", "above"), ("elevated",)],
}

STOPWORDS = set("""a an the and or with without of in on at by to for from into near next beside behind under over
some many few lots lot several two three four five one big small large little tall tiny huge old new very my our their
this that there is are be full filled inside outside room area scene view place where which while""".split())

# what the prompt's grammar words do (the reader's own small lists; WordNet has nouns only)
NUMBERS = {"a": 1, "an": 1, "one": 1, "single": 1, "lone": 1, "two": 2, "couple": 2, "pair": 2, "both": 2, "three": 3,
           "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8, "nine": 9, "ten": 10, "eleven": 11, "twelve": 12,
           "fifteen": 15, "twenty": 20, "few": 3, "some": 3, "several": 4, "many": 6, "lots": 6, "lot": 6, "numerous": 6,
           "plenty": 6, "dozen": 12, "dozens": 12, "hundreds": 100, "hundred": 100, "thousands": 1000}
PLURAL_COUNT = 3  # "trees", "chairs": a plural with no number
MAX_PER_KIND = 12  # more of one kind than this is built as this many, and said so
NEGATORS = {"no", "without", "not", "none", "nor", "zero", "never", "nothing", "nobody", "neither", "lacking"}
EMPTY_WORDS = {"empty", "bare", "deserted", "desolate", "barren", "vacant", "unfurnished", "nothing", "emptiness",
               "lifeless", "void", "uninhabited", "untouched", "featureless"}
OUTDOOR_CUES = {"sky", "skies", "sun", "clouds", "cloud", "horizon", "outdoors", "outdoor", "outside", "grass", "breeze",
                "sunshine", "open-air", "sunlit"}
INDOOR_CUES = {"indoor", "indoors", "inside", "interior", "ceiling", "walls"}
# words that end what a negation covers ("no chairs in the room": the room is not negated)
SCOPE_ENDS = {"in", "on", "at", "under", "over", "with", "by", "near", "beside", "behind", "from", "to", "for", "into",
              "is", "are", "but", "except", "while", "where", "which", "just", "only", "apart"}
# the kinds WordNet files as groups rather than above the kinds themselves
CATEGORY_WORDS = {"vegetation": ("tree", "pine", "palm", "bush", "plant", "cactus"), "greenery": ("tree", "pine", "palm", "bush", "plant"),
                  "foliage": ("tree", "pine", "palm", "bush", "plant"), "decor": ("painting", "vase", "rug", "plant", "statue"),
                  "decoration": ("painting", "vase", "rug", "plant", "statue"), "decorations": ("painting", "vase", "rug", "plant", "statue"),
                  "objects": ("*",), "things": ("*",), "anything": ("*",), "stuff": ("*",), "clutter": ("*",), "props": ("*",)}
POTTED = {"potted", "pot", "indoor"}  # "a potted tree" is a potted plant
# phrases the tables name directly (multi-word; WordNet is asked for the rest)
PHRASES = {"coffee_table": ("kind", "coffee_table"), "living_room": ("scene", "living_room"), "street_lamp": ("kind", "street_lamp"),
           "street_lamps": ("kind", "street_lamp"), "table_lamp": ("kind", "table_lamp"), "trash_can": ("kind", "trash_can"),
           "potted_plant": ("kind", "plant"), "salt_flat": ("scene", "plain"), "salt_flats": ("scene", "plain")}
OUTDOOR_FALLBACK = "plain"  # outdoors with no place word and nothing to vote: open level land


@dataclass
class ParsedPrompt:
    scene_type: str
    objects: list[str] = field(default_factory=list)  # kinds asked for, in prompt order, repeats kept (counts)
    styles: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    camera: str | None = None  # camera-height class from CAMERA_PHRASES ("low", "standing", "elevated"), None: unspecified
    camera_phrase: str | None = None  # the words that decided it
    empty: bool = False  # "empty", "bare", "nothing": nothing is added that the prompt did not ask for
    excluded: list[str] = field(default_factory=list)  # kinds the prompt negated ("no furniture", "without trees")
    categories: list[str] = field(default_factory=list)  # kinds a positive category word asked for ("furniture")
    ground: str | None = None  # a ground variant ("salt": a salt flat)
    scene_from: str = ""  # what decided the scene type, in words
    mapped: list[dict] = field(default_factory=list)  # {"word", "to", "via", "source"}: words read as another
    not_buildable: list[dict] = field(default_factory=list)  # {"words", "what", "negated"}
    ignored: list[str] = field(default_factory=list)
    counts: list[dict] = field(default_factory=list)  # {"kind", "count", "words"} in prompt order
    nonsense: bool = False  # words were given and none was understood

    def interpretation(self) -> dict:
        """What was understood, as JSON values (the scene's record and the API's answer)."""
        return {"scene_type": self.scene_type, "indoor": SCENE_TYPES[self.scene_type]["indoor"], "scene_from": self.scene_from,
                "objects": [dict(c) for c in self.counts], "excluded": list(self.excluded), "empty": self.empty,
                "styles": list(self.styles), "camera": self.camera, "camera_phrase": self.camera_phrase,
                "mapped": [dict(m) for m in self.mapped], "not_buildable": [dict(n) for n in self.not_buildable],
                "ignored": list(self.ignored), "ground": self.ground, "nonsense": self.nonsense, "notes": list(self.notes)}


def _camera_phrase(words: list[str]) -> tuple[str | None, str | None, set[int]]:
    """The first camera phrase in prompt order (longest at a position wins): class, phrase, its word indices."""
    phrases = sorted(((ph, cls) for cls, phs in CAMERA_PHRASES.items() for ph in phs), key=lambda x: -len(x[0]))
    for i in range(len(words)):
        for ph, cls in phrases:
            if tuple(words[i:i + len(ph)]) == ph:
                return cls, " ".join(ph).replace(" s ", "'s "), set(range(i, i + len(ph)))
    return None, None, set()


def _tokens(prompt: str) -> list[str]:
    """Lower-case words, digits and clause punctuation; accents dropped (café -> cafe, piñata -> pinata)."""
    plain = unicodedata.normalize("NFKD", prompt.lower())
    plain = "".join(c for c in plain if not unicodedata.combining(c))
    return re.findall(r"[a-z]+|\d+|[,.;:!?()]", plain)


@dataclass
class _Unit:
    kind: str  # "noun" | "count" | "neg" | "free" | "empty" | "cue" | "style" | "stop" | "punct" | "camera" | "word"
    start: int
    end: int  # exclusive token index
    text: str
    role: str = ""  # nouns: kind / scene / category / person / not_buildable / abstract / unknown
    target: str | None = None
    via: tuple[str, ...] = ()
    source: str = ""  # "vocabulary" or "wordnet"
    plural: bool = False
    value: object = None
    category: tuple[str, ...] = ()
    what: str = ""


def _lookup(word: str, tables: dict[str, tuple[str, str]]) -> tuple[str, str] | None:
    if word in tables:
        return tables[word]
    try:
        lemmas = _wordnet().wn.lemmas(word)
    except WordNetMissing:
        lemmas = [word[:-1]] if word.endswith("s") else []
    for lemma in lemmas + [word[:-1]] * word.endswith("s") + [word[:-2]] * word.endswith("es"):  # nightstands: not in WordNet
        if lemma in tables:
            return tables[lemma]
    return None


def _wordnet():
    from .words import mapper
    return mapper()


def _direct_tables() -> dict[str, tuple[str, str]]:
    table: dict[str, tuple[str, str]] = {}
    for k, ws in OBJECT_WORDS.items():
        for w in ws:
            table[w] = ("kind", k)
    for t, spec in SCENE_TYPES.items():
        for w in spec["words"]:
            table.setdefault(w, ("scene", t))
    return table


def _plural(word: str, lemma: str) -> bool:
    return word != lemma.replace(" ", "_") and (word.endswith("s") or word.endswith("i") or word in ("people", "children", "men", "women", "geese", "mice"))


def _units(tokens: list[str], camera_idx: set[int]) -> list[_Unit]:
    direct = _direct_tables()
    word_to_style = {w: s for s, ws in STYLES.items() for w in ws}
    units: list[_Unit] = []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if i in camera_idx:
            units.append(_Unit("camera", i, i + 1, tok))
            i += 1
            continue
        if not tok[0].isalnum():
            units.append(_Unit("punct", i, i + 1, tok))
            i += 1
            continue
        # a phrase of two or three words: the tables' own, else WordNet's (taken only where it means a thing)
        taken = False
        for n in (3, 2):
            seq = tokens[i:i + n]
            if len(seq) < n or any(not w.isalpha() or w in NEGATORS or j in camera_idx for j, w in enumerate(seq, i)):
                continue
            if seq[0] in NUMBERS or seq[-1] in STOPWORDS - {"room"}:
                continue
            key = "_".join(seq)
            if key in PHRASES:
                role, target = PHRASES[key]
                units.append(_Unit("noun", i, i + n, " ".join(seq), role, target, (), "vocabulary", key.endswith("s")))
                taken = True
                break
            try:
                m = _wordnet().meaning(key)
            except WordNetMissing:
                break
            if m.role in ("kind", "scene", "category", "not_buildable", "person"):
                units.append(_Unit("noun", i, i + n, " ".join(seq), m.role, m.target, m.via, "wordnet", _plural(key, m.lemma),
                                   category=m.category, what=m.what))
                taken = True
                break
        if taken:
            i = units[-1].end
            continue
        if tok.isdigit():
            units.append(_Unit("count", i, i + 1, tok, value=int(tok)))
        elif tok == "free" and units and units[-1].kind == "noun":
            units.append(_Unit("free", i, i + 1, tok))
        elif tok in NEGATORS:
            units.append(_Unit("neg", i, i + 1, tok))
            if tok == "nothing":
                units.append(_Unit("empty", i, i + 1, tok))
        elif tok in EMPTY_WORDS:
            units.append(_Unit("empty", i, i + 1, tok))
        elif tok in NUMBERS:
            units.append(_Unit("count", i, i + 1, tok, value=NUMBERS[tok]))
        elif tok in OUTDOOR_CUES or tok in INDOOR_CUES or (tok == "open" and i + 1 < len(tokens) and tokens[i + 1] in OUTDOOR_CUES | {"air"}):
            units.append(_Unit("cue", i, i + 1, tok, value="indoor" if tok in INDOOR_CUES else "outdoor"))
        else:
            hit = _lookup(tok, direct)
            style = word_to_style.get(tok)
            if style is not None:
                units.append(_Unit("style", i, i + 1, tok, value=style))
            if hit is not None and not (tok == "coffee" and i + 1 < len(tokens) and tokens[i + 1] == "table"):
                role, target = hit
                lemma = tok if tok in direct else next((w for w in (_safe_lemmas(tok)) if w in direct), tok)
                units.append(_Unit("noun", i, i + 1, tok, role, target, (lemma,) if lemma != tok else (), "vocabulary",
                                   tok not in direct or (tok.endswith("s") and tok[:-1] in direct) or tok in ("cacti", "shelves", "snowmen")))
            elif style is not None:
                pass
            elif tok in ("room", "rooms"):  # a room of no named type: indoors, the default room
                units.append(_Unit("noun", i, i + 1, tok, "scene", "room", (), "vocabulary", tok == "rooms"))
            elif tok in STOPWORDS:
                units.append(_Unit("stop", i, i + 1, tok))
            elif tok in CATEGORY_WORDS:
                kinds = CATEGORY_WORDS[tok]
                units.append(_Unit("noun", i, i + 1, tok, "category", None, (tok,), "vocabulary", True,
                                   category=tuple(KINDS_ALL if kinds == ("*",) else kinds)))
            else:
                try:
                    m = _wordnet().meaning(tok)
                except WordNetMissing:
                    m = None
                if m is None or m.role in ("unknown", "abstract"):
                    units.append(_Unit("word", i, i + 1, tok, m.role if m else "unknown"))
                else:
                    units.append(_Unit("noun", i, i + 1, tok, m.role, m.target, m.via, "wordnet", _plural(tok, m.lemma),
                                       category=m.category, what=m.what))
        i += 1
    return units


def _safe_lemmas(word: str) -> list[str]:
    try:
        return _wordnet().wn.lemmas(word)
    except WordNetMissing:
        return []


def _under(specific: str, general: str) -> bool:
    """Is kind ``specific`` a kind of ``general`` in WordNet (palm under tree)?"""
    try:
        from .words import KIND_ANCHORS
        m = _wordnet()
    except WordNetMissing:
        return False
    general_offs = {m._sense(s) for s in KIND_ANCHORS[general]}
    return any(general_offs & set(m.wn.ancestors(m._sense(s))) for s in KIND_ANCHORS[specific])


def parse_prompt(prompt: str) -> ParsedPrompt:
    tokens = _tokens(prompt)
    words = [t for t in tokens if t[0].isalnum()]
    camera, camera_phrase, camera_words = _camera_phrase(tokens)
    units = _units(tokens, camera_words)
    styles: list[str] = []
    scene_votes: dict[str, float] = {}
    scene_words: dict[str, list[str]] = {}
    cues = {"outdoor": [], "indoor": []}
    counts: list[dict] = []  # in prompt order
    excluded: list[str] = []
    categories: list[str] = []
    mapped: list[dict] = []
    not_buildable: list[dict] = []
    ignored: list[str] = []
    notes: list[str] = []
    empty = False
    ground = None
    pending: int | None = None
    negating = False
    room_words: list[str] = []
    understood = 0
    modifiers: list[_Unit] = []
    k = 0
    while k < len(units):
        u = units[k]
        if u.kind in ("camera",):
            understood += 1
        elif u.kind == "punct":
            negating, pending = False, None
        elif u.kind == "stop":
            if u.text in SCOPE_ENDS:
                negating = False
            if u.text not in ("of", "the"):
                pending = pending if u.text in ("a", "an") else pending
        elif u.kind == "count":  # a number starts a new, positive noun phrase ("no houses and two snowmen")
            after_negator = k > 0 and units[k - 1].kind in ("neg", "count") and negating  # "without a single tree"
            if not after_negator:
                pending = int(u.value) if not (u.text in ("a", "an") and pending is not None) else pending
                negating = False
            understood += 1
        elif u.kind == "neg":
            negating, pending = True, 0
            understood += 1
        elif u.kind == "empty":
            empty = True
            understood += 1
        elif u.kind == "cue":
            cues[str(u.value or "outdoor")].append(u.text)
            understood += 1
        elif u.kind == "style":
            if u.value not in styles:
                styles.append(str(u.value))
            understood += 1
        elif u.kind == "word":
            nxt = units[k + 1] if k + 1 < len(units) else None
            if nxt is not None and nxt.kind in ("noun", "cue") and nxt.start == u.end:
                modifiers.append(u)  # an adjective before its noun ("round table", "potted tree")
            else:
                ignored.append(u.text)
        elif u.kind == "free":  # "car-free": the noun before it is negated
            pass
        elif u.kind == "noun":
            # a run of nouns: the last is the head ("spaceship bridge", "stone house"); scene words in it still vote
            run = [u]
            while k + 1 < len(units) and units[k + 1].kind == "noun" and units[k + 1].start == run[-1].end:
                k += 1
                run.append(units[k])
            head = run[-1]
            negated = negating or (k + 1 < len(units) and units[k + 1].kind == "free")
            for mod in run[:-1]:
                if mod.role == "scene":
                    _vote(scene_votes, scene_words, mod, room_words)
                    _note_mapping(mod, mapped)
                elif mod.role == "kind" and head.role == "kind" and mod.target != head.target and _under(mod.target, head.target):
                    head = _Unit("noun", mod.start, head.end, f"{mod.text} {head.text}", "kind", mod.target, mod.via, mod.source, head.plural)
            phrase = " ".join(x.text for x in run)
            mods = [m.text for m in modifiers if m.end == run[0].start or m.end in [x.start for x in run]]
            modifiers = []
            understood += 1
            if head.role == "kind":
                target = head.target
                if target in ("tree", "palm", "bush") and any(m in POTTED for m in mods):
                    target, head.via = "plant", ("potted plant",)
                count = pending if pending is not None else (PLURAL_COUNT if head.plural else 1)
                words_used = " ".join([*mods, phrase]) if mods else phrase
                if negated or count == 0:
                    excluded.append(target)
                else:
                    same = next((c for c in counts if c["kind"] == target), None)
                    total = count + (same["count"] if same else 0)
                    if total > MAX_PER_KIND:
                        if not any(n.startswith(f"'{target}") or f"built (the most of one kind: {target})" in n for n in notes):
                            notes.append(f"'{words_used}': {total} asked, {MAX_PER_KIND} built (the most of one kind: {target})")
                        total = MAX_PER_KIND
                    if same:
                        same["count"] = int(total)
                        if words_used not in same["words"].split(", "):
                            same["words"] += f", {words_used}"
                    else:
                        counts.append({"kind": target, "count": int(total), "words": words_used})
                if target != head.target:  # "potted tree" -> plant: the whole phrase was read
                    head = _Unit("noun", head.start, head.end, words_used, "kind", target, head.via, "vocabulary", head.plural)
                _note_mapping(head, mapped, target)
            elif head.role == "scene":
                if negated:
                    ignored.append(phrase)
                else:
                    _vote(scene_votes, scene_words, head, room_words)
                    _note_mapping(head, mapped)
                    if head.target == "plain" and "salt" in phrase:
                        ground = "salt"
            elif head.role == "category":
                kinds = [c for c in head.category]
                if negated or pending == 0:
                    excluded.extend(c for c in kinds if c not in excluded)
                else:
                    categories.extend(c for c in kinds if c not in categories)
                mapped.append({"word": phrase, "to": "category: " + ", ".join(k.replace("_", " ") for k in kinds), "via": list(head.via),
                               "source": head.source})
            else:  # people, or a thing the generator has no kind for
                entry = {"words": phrase if not mods else " ".join([*mods, phrase]), "what": head.what or "a person", "negated": bool(negated)}
                not_buildable.append(entry)
            pending = None
        k += 1
    # scene type: the place words, outdoor ones winning ties and outdoor cues; else the objects; else the default
    excluded = list(dict.fromkeys(excluded))
    excluded += [k for k in KINDS_ALL if k not in excluded and any(_under(k, e) for e in excluded)]  # "no trees": no pines either
    objects = [c["kind"] for c in counts if c["kind"] not in excluded for _ in range(c["count"])]
    counts = [c for c in counts if c["kind"] not in excluded]
    scene_type, scene_from = _scene_type(scene_votes, scene_words, cues, objects, styles, room_words)
    if words:
        try:
            _wordnet()
        except WordNetMissing as exc:  # the tables' own words still work; the rest is reported, not guessed
            notes.append(f"{exc}: only the generator's own words were read")
    if not words:
        notes.append(f"empty prompt: default scene '{DEFAULT_SCENE}'")
    elif understood == 0 and not scene_votes:
        notes.append(f"nothing in the prompt was understood ({', '.join(dict.fromkeys(ignored))}): built the default '{DEFAULT_SCENE}'")
    if ignored:
        notes.insert(0, f"ignored words: {', '.join(dict.fromkeys(ignored))}")
    for m in mapped:
        if m["source"] == "wordnet":
            notes.append(f"'{m['word']}' read as {m['to']} (WordNet: {' -> '.join(m['via'])})")
    for n in not_buildable:
        notes.append(f"'{n['words']}' ({n['what']}): " + ("none built" if n["negated"] else "the generator cannot build it"))
    if excluded:
        notes.append("left out: " + ", ".join(k.replace("_", " ") for k in excluded))
    if empty:
        notes.append("empty: nothing added that the prompt did not ask for")
    if camera is not None:
        notes.append(f"camera height: '{camera_phrase}' -> {camera}")
    parsed = ParsedPrompt(scene_type, objects, styles, notes, camera, camera_phrase, empty, excluded, categories, ground,
                          scene_from, mapped, not_buildable, list(dict.fromkeys(ignored)), counts,
                          nonsense=bool(words) and understood == 0 and not scene_votes)
    return parsed


def _vote(votes: dict[str, float], words: dict[str, list[str]], u: _Unit, room_words: list[str]) -> None:
    if u.target == "room":
        room_words.append(u.text)
        return
    weight = 2.0
    votes[u.target] = votes.get(u.target, 0.0) + weight
    words.setdefault(u.target, []).append(u.text)


def _note_mapping(u: _Unit, mapped: list[dict], target: str | None = None) -> None:
    target = target or u.target
    name = (target or "").replace("_", " ")
    if u.text.replace(" ", "_") in (target, f"{target}s") or (target == "room"):
        if target == "room":
            mapped.append({"word": u.text, "to": "a room", "via": list(u.via), "source": u.source})
        return
    if u.source == "vocabulary" and not u.via and u.text in (name, name + "s"):
        return
    mapped.append({"word": u.text, "to": name, "via": list(u.via) or [u.text], "source": u.source})


def _scene_type(votes, words, cues, objects, styles, room_words) -> tuple[str, str]:
    outdoor = {t: v for t, v in votes.items() if not SCENE_TYPES[t]["indoor"]}
    indoor = {t: v for t, v in votes.items() if SCENE_TYPES[t]["indoor"]}
    order = list(SCENE_TYPES)
    best = lambda d: max(d, key=lambda t: (d[t], -order.index(t)))  # noqa: E731

    def typical(t: str) -> float:  # earlier in a type's defaults: more typical of it
        d = SCENE_TYPES[t]["defaults"]
        return sum(1.0 / (1 + d.index(k)) for k in objects if k in d)

    if outdoor and (not indoor or cues["outdoor"] or max(outdoor.values()) >= max(indoor.values())):
        t = best(outdoor)
        why = f"'{', '.join(words[t])}'"
        if indoor:
            why += f" (outdoors wins over '{', '.join(w for i in indoor for w in words[i])}')"
        return t, why
    if indoor and not (cues["outdoor"] and not cues["indoor"] and not room_words):
        t = best(indoor)
        return t, f"'{', '.join(words[t])}'"
    if "snowy" in styles and not room_words and not cues["indoor"]:
        return "snowy_village", "the snowy style"
    if cues["outdoor"] and not room_words and not cues["indoor"]:
        votes_out = {t: typical(t) for t in SCENE_TYPES if not SCENE_TYPES[t]["indoor"]}
        if objects and max(votes_out.values()) > 0:
            t = best(votes_out)
            return t, f"outdoors ('{', '.join(cues['outdoor'])}'), the objects"
        return OUTDOOR_FALLBACK, f"outdoors ('{', '.join(cues['outdoor'])}') with no place word: open land"
    indoor_kinds = {k for t in SCENE_TYPES if SCENE_TYPES[t]["indoor"] for k in SCENE_TYPES[t]["defaults"]}
    n_in = sum(k in indoor_kinds for k in objects)
    n_out = len(objects) - n_in
    if n_out > n_in and not room_words and not cues["indoor"]:
        v = {t: typical(t) for t in SCENE_TYPES if not SCENE_TYPES[t]["indoor"]}
        return best(v), "the objects (outdoor kinds)"
    if n_in:
        v = {t: typical(t) for t in SCENE_TYPES if SCENE_TYPES[t]["indoor"]}
        return best(v), "the objects (indoor kinds)"
    if room_words:
        return DEFAULT_SCENE, f"'{', '.join(room_words)}': a room of no type the generator knows, built as a {DEFAULT_SCENE.replace('_', ' ')}"
    return DEFAULT_SCENE, "no place word: the default"
