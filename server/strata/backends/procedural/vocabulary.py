"""The words a prompt can use: scene types, object kinds, styles; and the reader that turns a prompt into them.

The reader (``parse_prompt``): the tables' own words and phrases first, then WordNet (words.py) for
any other noun -- plurals to their base form, synonyms and hypernyms to the nearest kind or scene type
the generator builds, or a report that it cannot; numbers and quantifiers before a noun are its count
("two chairs", "a few trees"); "no" / "without" remove what follows (up to a preposition or a comma),
a category word removes all its kinds ("no furniture"); "empty" / "bare" add nothing unasked. The scene
type comes from every place word in the prompt, an outdoor one winning a tie, outdoor words (sky, sun)
deciding when no place is named. Unknown words are noted, never an error.

The tables are in ``prompt_words`` (re-exported here), the tokens and units in ``prompt_units``;
this module interprets the units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .prompt_units import _camera_phrase, _tokens, _under, _Unit, _units, _wordnet
from .prompt_words import (
    CAMERA_PHRASES, CATEGORY_WORDS, DEFAULT_SCENE, EMPTY_WORDS, INDOOR_CUES, KINDS_ALL, MAX_PER_KIND,
    NEGATORS, NUMBERS, OBJECT_WORDS, OUTDOOR_CUES, OUTDOOR_FALLBACK, PHRASES, PLURAL_COUNT, POTTED,
    SCENE_TYPES, SCOPE_ENDS, STOPWORDS, STYLES,
)
from .wordnet import WordNetMissing

__all__ = [
    "CAMERA_PHRASES", "CATEGORY_WORDS", "DEFAULT_SCENE", "EMPTY_WORDS", "INDOOR_CUES", "KINDS_ALL",
    "MAX_PER_KIND", "NEGATORS", "NUMBERS", "OBJECT_WORDS", "OUTDOOR_CUES", "OUTDOOR_FALLBACK", "PHRASES",
    "PLURAL_COUNT", "POTTED", "SCENE_TYPES", "SCOPE_ENDS", "STOPWORDS", "STYLES", "ParsedPrompt",
    "parse_prompt",
]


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
