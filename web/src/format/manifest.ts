/**
 * scene.json validation: the shared JSON Schema (shared-formats/scene.schema.json)
 * plus the rules a schema cannot state (SPEC.md "scene.json"), mirroring
 * strata/bundle/manifest.py so both sides name the same field.
 */
import Ajv2020, { type ErrorObject, type ValidateFunction } from 'ajv/dist/2020';
import schema from '../../../shared-formats/scene.schema.json';
import { FormatError } from './errors';
import { checkWalkable, type WalkableEntry } from './walkable';

export type { WalkableEntry } from './walkable';

export type Vec3 = [number, number, number];
export interface Aabb { min: Vec3; max: Vec3 }
/** coarser levels of a layer's or object's Gaussians (format version 2, SPEC.md 6.2); level 0 is the entry's file */
export interface LodLevel { file: string; splat_count: number; splat_size: number }
export interface LodEntry { splat_size: number; levels: LodLevel[] }
export interface LayerEntry {
  id: string;
  name: string;
  order: number;
  depth_range: [number, number];
  file: string;
  splat_count: number;
  aabb: Aabb;
  visible?: boolean;
  lod?: LodEntry;
}
export interface SupportPlane { kind: string; normal: Vec3; offset: number }
/** a support plane of the scene (scene.json "planes"): n . p = offset, fitted to the points in extent */
export interface ScenePlane { id: string; kind: string; normal: Vec3; offset: number; extent: Aabb; inliers?: number }
/** an object's contact shadow: world-space Gaussians, rebuilt by the server when the object moves */
export interface ShadowEntry { file: string; splat_count: number }
export interface ObjectEntry {
  id: string;
  label: string;
  layer: string;
  file: string;
  splat_count: number;
  local_aabb: Aabb;
  transform: { translation: Vec3; rotation: [number, number, number, number]; scale: number };
  support_plane: SupportPlane | null;
  shadow?: ShadowEntry | null;
  visible?: boolean;
  lod?: LodEntry;
}
export interface SceneManifest {
  format: 'strata-scene';
  /** 2 added lod; version 1 bundles still read */
  format_version: 1 | 2;
  scene_id: string;
  revision: number;
  created_at: string;
  prompt: string;
  settings: Record<string, unknown>;
  layers: LayerEntry[];
  objects: ObjectEntry[];
  planes?: ScenePlane[];
  /** where a person can stand (SPEC.md "scene.json"); absent in bundles written before it */
  walkable?: WalkableEntry;
  metrics: Record<string, number | string | null>;
}

export const MAX_MANIFEST_BYTES = 4 * 1024 * 1024;
const UNIT_TOLERANCE = 1e-3;
let validator: ValidateFunction | null = null; // compiled on first use, not at import

function compiled(): ValidateFunction {
  validator ??= new Ajv2020({ allErrors: true, strict: false }).compile(schema);
  return validator;
}

/** "/layers/0/file" -> "layers[0].file" (the Python side's field names). */
function fieldOf(error: ErrorObject): string {
  const parts = error.instancePath.split('/').slice(1);
  let out = '';
  for (const part of parts) out += /^\d+$/.test(part) ? `[${part}]` : out ? `.${part}` : part;
  return out || '(root)';
}

function rule(ok: boolean, field: string, message: string): void {
  if (!ok) throw new FormatError('scene.json', field, message);
}

export function validateManifest(manifest: unknown): SceneManifest {
  const validate = compiled();
  if (!validate(manifest)) {
    // the shallowest error first, as the Python validator reports it
    const errors = [...(validate.errors ?? [])].sort((a, b) => {
      const da = a.instancePath.split('/').length;
      const db = b.instancePath.split('/').length;
      return da - db || (a.instancePath < b.instancePath ? -1 : a.instancePath > b.instancePath ? 1 : 0);
    });
    const e = errors[0];
    throw new FormatError('scene.json', fieldOf(e), `${e.message ?? 'invalid'}${e.params ? ` ${JSON.stringify(e.params)}` : ''}`);
  }
  const m = manifest as SceneManifest;
  const layerIds = new Set<string>();
  const orders = new Set<number>();
  const files = new Set<string>();
  m.layers.forEach((layer, i) => {
    rule(!layerIds.has(layer.id), `layers[${i}].id`, `duplicate layer id '${layer.id}'`);
    rule(!orders.has(layer.order), `layers[${i}].order`, `duplicate layer order ${layer.order}`);
    rule(!files.has(layer.file), `layers[${i}].file`, `file '${layer.file}' is used twice`);
    rule(layer.depth_range[0] <= layer.depth_range[1], `layers[${i}].depth_range`, 'near must be <= far');
    rule(layer.aabb.min.every((v, a) => v <= layer.aabb.max[a]), `layers[${i}].aabb`, 'min must be <= max on every axis');
    layerIds.add(layer.id);
    orders.add(layer.order);
    files.add(layer.file);
  });
  const objectIds = new Set<string>();
  m.objects.forEach((obj, i) => {
    rule(!objectIds.has(obj.id), `objects[${i}].id`, `duplicate object id '${obj.id}'`);
    rule(layerIds.has(obj.layer), `objects[${i}].layer`, `no layer '${obj.layer}'`);
    rule(!files.has(obj.file), `objects[${i}].file`, `file '${obj.file}' is used twice`);
    rule(obj.local_aabb.min.every((v, a) => v <= obj.local_aabb.max[a]), `objects[${i}].local_aabb`, 'min must be <= max on every axis');
    const qn = Math.hypot(...obj.transform.rotation);
    rule(Math.abs(qn - 1) <= UNIT_TOLERANCE, `objects[${i}].transform.rotation`, `quaternion length ${qn.toFixed(6)} is not 1`);
    if (obj.support_plane !== null) {
      const nn = Math.hypot(...obj.support_plane.normal);
      rule(Math.abs(nn - 1) <= UNIT_TOLERANCE, `objects[${i}].support_plane.normal`, `length ${nn.toFixed(6)} is not 1`);
    }
    objectIds.add(obj.id);
    files.add(obj.file);
  });
  const checkLod = (entry: LayerEntry | ObjectEntry, field: string) => {
    if (entry.lod === undefined) return;
    rule(m.format_version >= 2, `${field}.lod`, 'level of detail needs format_version 2');
    let count = entry.splat_count;
    entry.lod.levels.forEach((level, k) => {
      rule(!files.has(level.file), `${field}.lod.levels[${k}].file`, `file '${level.file}' is used twice`);
      rule(level.splat_count < count, `${field}.lod.levels[${k}].splat_count`, `${level.splat_count} is not fewer than the finer level's ${count}`);
      files.add(level.file);
      count = level.splat_count;
    });
  };
  m.layers.forEach((layer, i) => checkLod(layer, `layers[${i}]`));
  m.objects.forEach((obj, i) => checkLod(obj, `objects[${i}]`));
  m.objects.forEach((obj, i) => {
    if (obj.shadow) {
      rule(!files.has(obj.shadow.file), `objects[${i}].shadow.file`, `file '${obj.shadow.file}' is used twice`);
      files.add(obj.shadow.file);
    }
  });
  const planeIds = new Set<string>();
  (m.planes ?? []).forEach((plane, i) => {
    rule(!planeIds.has(plane.id), `planes[${i}].id`, `duplicate plane id '${plane.id}'`);
    const nn = Math.hypot(...plane.normal);
    rule(Math.abs(nn - 1) <= UNIT_TOLERANCE, `planes[${i}].normal`, `length ${nn.toFixed(6)} is not 1`);
    rule(plane.extent.min.every((v, a) => v <= plane.extent.max[a]), `planes[${i}].extent`, 'min must be <= max on every axis');
    planeIds.add(plane.id);
  });
  if (m.walkable !== undefined) checkWalkable(m.walkable);
  return m;
}

export function parseManifest(data: Uint8Array | string): SceneManifest {
  const size = typeof data === 'string' ? data.length : data.byteLength;
  if (size > MAX_MANIFEST_BYTES) throw new FormatError('scene.json', '(root)', `${size} bytes exceeds ${MAX_MANIFEST_BYTES}`);
  let parsed: unknown;
  try {
    parsed = JSON.parse(typeof data === 'string' ? data : new TextDecoder('utf-8', { fatal: true }).decode(data));
  } catch (err) {
    throw new FormatError('scene.json', '(root)', `not valid JSON (${(err as Error).message})`);
  }
  return validateManifest(parsed);
}
