"""The words a prompt can use: scene types (with their place words and default objects), object kinds,
styles, camera phrases, and the small closed-class tables the reader (``vocabulary.parse_prompt``) needs:
numbers, negators, emptiness words, indoor / outdoor cues, category words, multi-word phrases.
"""

from __future__ import annotations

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
