/**
 * The SH basis constants (format/sh-basis.ts) as shader declarations, generated like gpu-layout.ts's
 * structs: preprocess.wgsl gets WGSL_SH_BASIS prepended, splat.vert GLSL_SH_BASIS after its #version.
 * Neither shader types a constant of its own (sh-constants.test.ts checks).
 */
import { SH_BASIS } from '../format/sh-basis';

/** A number as a WGSL / GLSL float literal that reads back to the same double (JS's shortest round trip). */
export const floatLiteral = (v: number) => (Number.isInteger(v) ? `${v}.0` : String(v));

const BANDS = [['C1', [SH_BASIS.C1]], ['C2', SH_BASIS.C2], ['C3', SH_BASIS.C3]] as const;

/** `const C1: f32 = ...; const C2 = array<f32, 5>(...); ...` */
export const WGSL_SH_BASIS = BANDS.map(([name, v]) =>
  v.length === 1 ? `const ${name}: f32 = ${floatLiteral(v[0])};` : `const ${name} = array<f32, ${v.length}>(${v.map(floatLiteral).join(', ')});`).join('\n') + '\n';

/** `const float C1 = ...; const float C2[5] = float[5](...); ...` (GLSL ES 3.00) */
export const GLSL_SH_BASIS = BANDS.map(([name, v]) =>
  v.length === 1 ? `const float ${name} = ${floatLiteral(v[0])};` : `const float ${name}[${v.length}] = float[${v.length}](${v.map(floatLiteral).join(', ')});`).join('\n');
