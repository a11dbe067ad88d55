import { readFileSync } from 'node:fs';
import { join } from 'node:path';
import { describe, expect, it } from 'vitest';
import { REPO } from '../format/test-support';
import { HttpEditServer, takeToken } from './edit-api';
import { EditConflict, EditFailed } from './edit-session';

const example = JSON.parse(readFileSync(join(REPO, 'shared-formats', 'examples', 'scene.json'), 'utf8'));
const T = { translation: [1, 2, 3] as [number, number, number], rotation: [0, 0, 0, 1] as [number, number, number, number], scale: 1 };

function server(answer: (url: string, init: RequestInit) => Response, token: string | null = null) {
  const calls: { url: string; init: RequestInit }[] = [];
  const fetcher = (async (url: string, init: RequestInit) => {
    calls.push({ url, init });
    return answer(url, init);
  }) as unknown as typeof fetch;
  return { calls, api: new HttpEditServer('s-0123456789ab', '/scenes/s-0123456789ab/', fetcher, token) };
}
const json = (status: number, body: unknown) => new Response(JSON.stringify(body), { status, headers: { 'Content-Type': 'application/json' } });

describe('HttpEditServer', () => {
  it('PATCHes the object with base_revision and the transform, and returns the validated scene with the clamp reason', async () => {
    const { calls, api } = server(() => json(200, { scene_id: 's', revision: 5, scene: { ...example, revision: 5 }, clamped: 'inside wall plane-1: pushed back 0.20 m' }), 'tok');
    const r = await api.moveObject('obj-1', 4, T);
    expect(calls[0].url).toBe('/api/scenes/s-0123456789ab/objects/obj-1');
    expect(calls[0].init.method).toBe('PATCH');
    expect(JSON.parse(calls[0].init.body as string)).toEqual({ base_revision: 4, transform: T });
    expect((calls[0].init.headers as Record<string, string>).Authorization).toBe('Bearer tok');
    expect([r.revision, r.clamped]).toEqual([5, 'inside wall plane-1: pushed back 0.20 m']);
  });

  it('a 409 stale_revision is an EditConflict with the current revision; other errors are EditFailed naming the field', async () => {
    const stale = server(() => json(409, { error: { code: 'stale_revision', message: 'the scene is at revision 7', field: 'base_revision' }, revision: 7 })).api;
    await expect(stale.moveObject('obj-1', 4, T)).rejects.toEqual(new EditConflict(7, 'the scene is at revision 7'));
    const bad = server(() => json(400, { error: { code: 'bad_edit', message: 'must be a number in (0, 100]', field: 'transform.scale' } })).api;
    await expect(bad.moveObject('obj-1', 4, T)).rejects.toThrow('must be a number in (0, 100] (transform.scale)');
    const nothing = server(() => json(409, { error: { code: 'nothing_to_undo', message: 'there is no edit to undo', field: 'base_revision' } })).api;
    const err = await nothing.undo(3).catch((e: unknown) => e);
    expect(err).toBeInstanceOf(EditFailed);
    expect((err as EditFailed).code).toBe('nothing_to_undo');
    const locked = server(() => json(401, { error: { code: 'unauthorized', message: 'no', field: 'Authorization' } })).api;
    await expect(locked.undo(3)).rejects.toThrow('#token=');
  });

  it('refuses an answer whose scene breaks the schema (a broken answer never replaces a good scene)', async () => {
    const { api } = server(() => json(200, { revision: 5, scene: { ...example, layers: 'none' } }));
    await expect(api.moveObject('obj-1', 4, T)).rejects.toThrow(/layers/);
  });
});

describe('takeToken', () => {
  it('takes the token out of the fragment and keeps the rest', () => {
    expect(takeToken('#cam=1,2,3,0,0,60&token=abc%2Fd&ui=0')).toEqual({ token: 'abc/d', hash: '#cam=1,2,3,0,0,60&ui=0' });
    expect(takeToken('#token=x')).toEqual({ token: 'x', hash: '' });
    expect(takeToken('#cam=1,2,3,0,0,60')).toEqual({ token: null, hash: '#cam=1,2,3,0,0,60' });
  });
});
