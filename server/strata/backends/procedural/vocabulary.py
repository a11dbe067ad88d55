"""The words a prompt can use: scene types, object kinds, styles. Unknown words are noted, never an error."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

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

STYLES: dict[str, list[str]] = {
    "noon": ["noon", "midday", "sunny", "bright", "day", "daytime", "summer"],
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


@dataclass
class ParsedPrompt:
    scene_type: str
    objects: list[str] = field(default_factory=list)  # kinds asked for, in prompt order, repeats kept
    styles: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    camera: str | None = None  # camera-height class from CAMERA_PHRASES ("low", "standing", "elevated"), None: unspecified
    camera_phrase: str | None = None  # the words that decided it


def _camera_phrase(words: list[str]) -> tuple[str | None, str | None, set[int]]:
    """The first camera phrase in prompt order (longest at a position wins): class, phrase, its word indices."""
    phrases = sorted(((ph, cls) for cls, phs in CAMERA_PHRASES.items() for ph in phs), key=lambda x: -len(x[0]))
    for i in range(len(words)):
        for ph, cls in phrases:
            if tuple(words[i:i + len(ph)]) == ph:
                return cls, " ".join(ph).replace(" s ", "'s "), set(range(i, i + len(ph)))
    return None, None, set()


def parse_prompt(prompt: str) -> ParsedPrompt:
    words = re.findall(r"[a-z]+", prompt.lower())
    scene_scores: dict[str, int] = {}
    objects: list[str] = []
    styles: list[str] = []
    unknown: list[str] = []
    word_to_kind = {w: k for k, ws in OBJECT_WORDS.items() for w in ws}
    word_to_style = {w: s for s, ws in STYLES.items() for w in ws}
    word_to_scene = {w: t for t, spec in SCENE_TYPES.items() for w in spec["words"]}
    camera, camera_phrase, camera_words = _camera_phrase(words)
    for i, word in enumerate(words):
        known = i in camera_words
        if word in word_to_scene:
            scene_scores[word_to_scene[word]] = scene_scores.get(word_to_scene[word], 0) + 2
            known = True
        if word in word_to_style:
            if word_to_style[word] not in styles:
                styles.append(word_to_style[word])
            known = True
        if word in word_to_kind:
            kind = word_to_kind[word]
            if word == "coffee" and i + 1 < len(words) and words[i + 1] == "table":
                kind = "coffee_table"
            if not (word == "table" and i > 0 and words[i - 1] == "coffee"):
                objects.append(kind)
            known = True
        if word in ("room", "house") and "living" not in words:
            known = True
        if not known and word not in STOPWORDS:
            unknown.append(word)
    if "snowy" in styles and not scene_scores:
        scene_scores["snowy_village"] = 1
    if scene_scores:
        scene_type = max(scene_scores, key=lambda t: (scene_scores[t], -list(SCENE_TYPES).index(t)))
    else:  # no scene word: infer from the objects, else the default
        indoor = sum(k in SCENE_TYPES["living_room"]["defaults"] + SCENE_TYPES["kitchen"]["defaults"]
                     + SCENE_TYPES["bedroom"]["defaults"] + SCENE_TYPES["office"]["defaults"] for k in objects)
        outdoor = len(objects) - indoor
        scene_type = DEFAULT_SCENE
        if outdoor > indoor:
            votes = {t: sum(k in SCENE_TYPES[t]["defaults"] for k in objects) for t in SCENE_TYPES if not SCENE_TYPES[t]["indoor"]}
            scene_type = max(votes, key=votes.get)
        elif indoor:
            votes = {t: sum(k in SCENE_TYPES[t]["defaults"] for k in objects) for t in SCENE_TYPES if SCENE_TYPES[t]["indoor"]}
            scene_type = max(votes, key=votes.get)
    notes = [f"ignored words: {', '.join(dict.fromkeys(unknown))}"] if unknown else []
    if not words:
        notes.append(f"empty prompt: default scene '{DEFAULT_SCENE}'")
    if camera is not None:
        notes.append(f"camera height: '{camera_phrase}' -> {camera}")
    return ParsedPrompt(scene_type, objects, styles, notes, camera, camera_phrase)
