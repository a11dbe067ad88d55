/**
 * Opening a scene bundle for the viewer: scene.json fetched and validated (format/manifest.ts), or, when
 * there is none yet, why not in plain words (no such scene, still being made, failed) with its panorama.
 */
import { parseManifest } from '../format/manifest';
import { LoadError } from '../format/splat-loader';
import type { SplatSink } from '../scene/scene';
import { Scene } from '../scene/scene';
import { api, ServerError } from './api';

export class MissingBundle extends Error {
  constructor(
    readonly title: string,
    message: string,
  ) {
    super(message);
  }
}

export async function openBundle(id: string, sink: SplatSink, title: HTMLElement): Promise<Scene> {
  const base = `/scenes/${encodeURIComponent(id)}/`;
  let response: Response;
  try {
    response = await fetch(`${base}scene.json`);
  } catch (err) {
    throw new LoadError('network', `the server could not be reached (${(err as Error).message})`);
  }
  if (response.status === 404) {
    // no bundle: does the scene exist at all?
    const summary = await api.scene(id).catch((err: unknown) => {
      if (err instanceof ServerError && err.status === 404) throw new MissingBundle('There is no such scene', `No scene '${id}' is on this server; the home page lists the scenes there are.`);
      throw err;
    });
    title.textContent = summary.prompt || id;
    const why = summary.status === 'pending' ? 'it is still being made' : summary.status === 'failed' ? 'making it failed' : 'it has no 3D layers yet';
    throw new MissingBundle('This scene cannot be shown in 3D yet', `The scene exists, but ${why}. Its panorama is shown instead.`);
  }
  if (!response.ok) throw new LoadError('network', `${base}scene.json: HTTP ${response.status} ${response.statusText}`);
  const manifest = parseManifest(new Uint8Array(await response.arrayBuffer()));
  return Scene.fromManifest(manifest, base, sink);
}

export async function showPanorama(root: HTMLElement, id: string): Promise<void> {
  const summary = await api.scene(id).catch(() => null);
  if (!summary?.panorama) return;
  const side = root.querySelector('#viewer-error') as HTMLElement;
  side.append(Object.assign(document.createElement('img'), { id: 'panorama', src: summary.panorama, alt: summary.prompt, className: 'panorama' }));
  if (summary.prompt) (root.querySelector('#viewer-title') as HTMLElement).textContent = summary.prompt;
}
