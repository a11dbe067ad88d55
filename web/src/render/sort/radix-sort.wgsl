// Stable LSD radix sort of (key, value) u32 pairs, RADIX_BITS per pass; the caller runs 32 / RADIX_BITS
// passes. The element count is read from `count` on the GPU (written by the preprocess pass), so the CPU
// never learns it. A tile is ROUNDS * RADIX consecutive elements, one workgroup each.
//   args:      one thread: dispatch args (tiles, 1, 1) for histogram and scatter from `count`.
//   histogram: per tile digit counts -> tile_hist[tile * RADIX + digit], and their sum -> digit_total.
//   scan:      one workgroup: tile_hist becomes each (tile, digit)'s first output slot.
//   scatter:   per tile, in index order, each element goes to its digit's next slot (stable).

// Set from radix-sort.ts. One thread per digit: the workgroup size is RADIX.
override RADIX_BITS: u32;
override ROUNDS: u32;
override RADIX: u32 = 1u << RADIX_BITS;
override MASK_WORDS: u32 = RADIX / 32u; // one bit per thread, per digit

struct SortParams {
  shift: u32,
};

@group(0) @binding(0) var<uniform> params: SortParams;
@group(0) @binding(1) var<storage, read> count: array<u32>;
@group(0) @binding(2) var<storage, read> keys_in: array<u32>;
@group(0) @binding(3) var<storage, read> values_in: array<u32>;
@group(0) @binding(4) var<storage, read_write> keys_out: array<u32>;
@group(0) @binding(5) var<storage, read_write> values_out: array<u32>;
@group(0) @binding(6) var<storage, read_write> tile_hist: array<u32>;
@group(0) @binding(7) var<storage, read_write> digit_total: array<atomic<u32>>;
@group(0) @binding(8) var<storage, read_write> dispatch_args: array<u32>;

var<workgroup> local_hist: array<atomic<u32>, RADIX>;
var<workgroup> masks: array<atomic<u32>, RADIX * MASK_WORDS>;
var<workgroup> next_slot: array<u32, RADIX>;
var<workgroup> digit_start: array<u32, RADIX>;

fn tile_size() -> u32 {
  return ROUNDS * RADIX;
}

@compute @workgroup_size(1)
fn write_args() {
  let tiles = (count[0] + tile_size() - 1u) / tile_size();
  dispatch_args[0] = tiles;
  dispatch_args[1] = 1u;
  dispatch_args[2] = 1u;
}

@compute @workgroup_size(RADIX)
fn histogram(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_index) t: u32) {
  let n = count[0];
  atomicStore(&local_hist[t], 0u);
  workgroupBarrier();
  let first = wg.x * tile_size();
  for (var r = 0u; r < ROUNDS; r++) {
    let i = first + r * RADIX + t;
    if (i < n) {
      atomicAdd(&local_hist[(keys_in[i] >> params.shift) & (RADIX - 1u)], 1u);
    }
  }
  workgroupBarrier();
  let c = atomicLoad(&local_hist[t]);
  tile_hist[wg.x * RADIX + t] = c;
  if (c != 0u) {
    atomicAdd(&digit_total[t], c);
  }
}

@compute @workgroup_size(RADIX)
fn scan(@builtin(local_invocation_index) t: u32) {
  let tiles = (count[0] + tile_size() - 1u) / tile_size();
  // exclusive scan of the RADIX digit totals (Hillis-Steele, inclusive, then shifted)
  digit_start[t] = atomicLoad(&digit_total[t]);
  workgroupBarrier();
  for (var step = 1u; step < RADIX; step = step * 2u) {
    var v = digit_start[t];
    if (t >= step) {
      v = v + digit_start[t - step];
    }
    workgroupBarrier();
    digit_start[t] = v;
    workgroupBarrier();
  }
  var running = digit_start[t] - atomicLoad(&digit_total[t]);
  // thread t owns digit t: walk the tiles in order
  for (var tile = 0u; tile < tiles; tile++) {
    let at = tile * RADIX + t;
    let c = tile_hist[at];
    tile_hist[at] = running;
    running = running + c;
  }
}

@compute @workgroup_size(RADIX)
fn scatter(@builtin(workgroup_id) wg: vec3u, @builtin(local_invocation_index) t: u32) {
  let n = count[0];
  next_slot[t] = tile_hist[wg.x * RADIX + t];
  let first = wg.x * tile_size();
  let word = t / 32u;
  let bit = 1u << (t % 32u);
  for (var r = 0u; r < ROUNDS; r++) {
    for (var k = 0u; k < MASK_WORDS; k++) {
      atomicStore(&masks[t * MASK_WORDS + k], 0u);
    }
    workgroupBarrier();
    let i = first + r * RADIX + t;
    let valid = i < n;
    var key = 0u;
    var digit = 0u;
    if (valid) {
      key = keys_in[i];
      digit = (key >> params.shift) & (RADIX - 1u);
      atomicOr(&masks[digit * MASK_WORDS + word], bit);
    }
    workgroupBarrier();
    var rank = 0u;
    var total = 0u;
    if (valid) {
      for (var k = 0u; k < MASK_WORDS; k++) {
        let m = atomicLoad(&masks[digit * MASK_WORDS + k]);
        total = total + countOneBits(m);
        if (k < word) {
          rank = rank + countOneBits(m);
        } else if (k == word) {
          rank = rank + countOneBits(m & (bit - 1u));
        }
      }
      let dst = next_slot[digit] + rank;
      keys_out[dst] = key;
      values_out[dst] = values_in[i];
    }
    workgroupBarrier();
    if (valid && rank + 1u == total) {
      next_slot[digit] = next_slot[digit] + total;
    }
    workgroupBarrier();
  }
}
