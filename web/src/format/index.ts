export { FormatError } from './errors';
export { SH_C0, allocSplats, flipYZ, shRestCount, splatBuffers, type SplatData } from './splats';
export { decodeSpz, streamSizes, type SpzInfo } from './spz';
export { decodePly } from './ply';
export { decodeDotSplat } from './dot-splat';
export { decodeSplatFile, sniffFormat, type SplatFormat } from './decode';
export { parseManifest, validateManifest, type SceneManifest, type LayerEntry, type ObjectEntry } from './manifest';
