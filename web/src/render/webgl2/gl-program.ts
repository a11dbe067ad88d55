/**
 * The WebGL2 renderer's two programs: the splat program (splat.vert / splat.frag, the shared constants
 * injected as #defines from the TS that owns them: the EWA reference's numbers and the Splat struct's bit
 * fields; the SH basis constants from sh-constants.ts) and the composite program (composite.vert / composite.frag: the float accumulation over the
 * background), with their uniform locations.
 */
import { ANTIALIASED_BIT, MODEL_INDEX_BITS, NO_SH, SH_DEGREE_SHIFT } from '../gpu-layout';
import { REFERENCE } from '../raster-constants';
import { GLSL_SH_BASIS, floatLiteral as glsl } from '../sh-constants';
import compositeFrag from './composite.frag?raw';
import compositeVert from './composite.vert?raw';
import splatFrag from './splat.frag?raw';
import splatVert from './splat.vert?raw';

const SPLAT_UNIFORMS = ['u_splats', 'u_sh', 'u_models', 'u_view', 'u_cam_pos', 'u_focal', 'u_principal', 'u_viewport', 'u_near', 'u_target'] as const;
const COMPOSITE_UNIFORMS = ['u_accumulated', 'u_background'] as const;

export interface GlPrograms {
  splat: WebGLProgram;
  composite: WebGLProgram;
  uniforms: Record<(typeof SPLAT_UNIFORMS)[number], WebGLUniformLocation | null>;
  compositeUniforms: Record<(typeof COMPOSITE_UNIFORMS)[number], WebGLUniformLocation | null>;
}

export function createPrograms(gl: WebGL2RenderingContext): GlPrograms {
  const defines = [
    `#define LOW_PASS ${glsl(REFERENCE.LOW_PASS)}`, `#define ALPHA_MIN ${glsl(REFERENCE.ALPHA_MIN)}`, `#define ALPHA_MAX ${glsl(REFERENCE.ALPHA_MAX)}`,
    `#define SMALL_RADIUS ${glsl(REFERENCE.SMALL_RADIUS)}`, `#define MAX_RADIUS ${glsl(REFERENCE.MAX_RADIUS)}`, `#define FRUSTUM_CLAMP ${glsl(REFERENCE.FRUSTUM_CLAMP)}`,
    `#define MODEL_INDEX_BITS ${MODEL_INDEX_BITS}u`, `#define SH_DEGREE_SHIFT ${SH_DEGREE_SHIFT}u`, `#define ANTIALIASED_BIT ${ANTIALIASED_BIT}u`, `#define NO_SH ${NO_SH}u`,
  ].join('\n');
  const splat = program(gl, 'splat', withDefines(splatVert, `${defines}\n${GLSL_SH_BASIS}`), withDefines(splatFrag, defines));
  const composite = program(gl, 'composite', compositeVert, compositeFrag);
  const loc = <K extends string>(p: WebGLProgram, names: readonly K[]) => Object.fromEntries(names.map((n) => [n, gl.getUniformLocation(p, n)])) as Record<K, WebGLUniformLocation | null>;
  return { splat, composite, uniforms: loc(splat, SPLAT_UNIFORMS), compositeUniforms: loc(composite, COMPOSITE_UNIFORMS) };
}

/** `defines` inserted after the source's first line (its #version). */
export function withDefines(source: string, defines: string): string {
  const nl = source.indexOf('\n');
  return `${source.slice(0, nl + 1)}${defines}\n${source.slice(nl + 1)}`;
}

export function program(gl: WebGL2RenderingContext, label: string, vs: string, fs: string): WebGLProgram {
  const compile = (type: number, src: string) => {
    const s = gl.createShader(type)!;
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(`${label} ${type === gl.VERTEX_SHADER ? 'vertex' : 'fragment'} shader: ${gl.getShaderInfoLog(s)}`);
    return s;
  };
  const p = gl.createProgram()!;
  gl.attachShader(p, compile(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, compile(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(`${label} program: ${gl.getProgramInfoLog(p)}`);
  return p;
}
