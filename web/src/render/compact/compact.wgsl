// Compaction of the splat store (compact.ts): every word of the packed destination is read from its live
// range in the source, found by a binary search over the moves (sorted by destination); a Gaussian's
// shBase word is rebased by how far its range's SH floats moved. The CPU twin is render/compaction.ts.

override WORKGROUP_SIZE: u32;
override SPLAT_WORDS: u32;
override SH_BASE_WORD: u32;
override NO_SH: u32;

struct Move {
  src: u32,      // first splat of the range in the source
  dst: u32,      // first splat in the destination
  count: u32,
  sh_delta: u32, // SH floats moved down by this much (subtracted from shBase)
}

struct Params {
  words: u32,    // destination words to write (splats * SPLAT_WORDS)
  moves: u32,
  _pad0: u32,
  _pad1: u32,
}

@group(0) @binding(0) var<storage, read> src_words: array<u32>;
@group(0) @binding(1) var<storage, read_write> dst_words: array<u32>;
@group(0) @binding(2) var<storage, read> moves: array<Move>;
@group(0) @binding(3) var<uniform> params: Params;

@compute @workgroup_size(WORKGROUP_SIZE)
fn compact(@builtin(global_invocation_id) gid: vec3u, @builtin(num_workgroups) groups: vec3u) {
  let stride = groups.x * WORKGROUP_SIZE;
  for (var w = gid.x; w < params.words; w += stride) {
    let splat = w / SPLAT_WORDS;
    let word = w % SPLAT_WORDS;
    var lo = 0u;
    var hi = params.moves - 1u;
    while (lo < hi) {
      let mid = (lo + hi + 1u) / 2u;
      if (moves[mid].dst <= splat) { lo = mid; } else { hi = mid - 1u; }
    }
    let m = moves[lo];
    var value = src_words[(m.src + splat - m.dst) * SPLAT_WORDS + word];
    if (word == SH_BASE_WORD && value != NO_SH) {
      value = value - m.sh_delta;
    }
    dst_words[w] = value;
  }
}
