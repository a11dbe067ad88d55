import { describe, expect, it } from 'vitest';
import { cameraRotation, viewMatrix, type CameraPose } from '../camera/camera';
import { DEFAULT_LOCOMOTION, Locomotion } from './locomotion';
import { alignRig, headingOf, invertRigid, multiply, poseOfHead, rigMatrix, transformPoint, turnAbout, worldView, type Rig } from './xr-math';

/** tracking <- head for a head at `p` with the viewer's yaw / pitch (what an XR runtime reports as a pose) */
function headPose(p: [number, number, number], yaw: number, pitch: number): Float32Array {
  const r = cameraRotation({ position: p, yaw, pitch, fovY: 60 });
  const m = new Float32Array(16);
  for (let row = 0; row < 3; row++) for (let col = 0; col < 3; col++) m[col * 4 + row] = r[row * 3 + col];
  m.set([...p, 1], 12);
  return m;
}

const close = (a: ArrayLike<number>, b: ArrayLike<number>, eps = 1e-5) => {
  expect(a.length).toBe(b.length);
  for (let i = 0; i < a.length; i++) expect(Math.abs(a[i] - b[i])).toBeLessThan(eps);
};

describe('XR matrices', () => {
  it('a head pose as the runtime reports it, through an identity rig, is the desktop view matrix of that pose', () => {
    const pose: CameraPose = { position: [0.3, 1.6, -0.4], yaw: 25, pitch: -12, fovY: 90 };
    const head = headPose(pose.position, pose.yaw, pose.pitch);
    close(worldView(invertRigid(head), { position: [0, 0, 0], yaw: 0 }), viewMatrix(pose));
    close(multiply(head, invertRigid(head)), new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]));
  });

  it('entering VR puts the tracked head at the desktop camera, facing its yaw', () => {
    const camera: CameraPose = { position: [2, 0.5, -3], yaw: 40, pitch: 10, fovY: 60 };
    const head = headPose([0.2, 1.6, 0.1], -15, 5);
    const rig = alignRig(camera, head);
    const world = multiply(rigMatrix(rig), head);
    close([world[12], world[13], world[14]], camera.position);
    expect(headingOf(world)).toBeCloseTo(40, 4);
    // the eye's world view: the desktop camera's, with the head's own pitch
    close(worldView(invertRigid(head), rig), viewMatrix({ ...camera, pitch: 5 }), 1e-4);
    const back = poseOfHead(world, 60);
    expect(back.yaw).toBeCloseTo(40, 4);
    expect(back.pitch).toBeCloseTo(5, 4);
  });

  it('a snap turn turns the view about the head, which stays where it was', () => {
    const rig: Rig = { position: [1, 0, 2], yaw: 10 };
    const head = headPose([0.5, 1.6, -0.3], 0, 0);
    const before = multiply(rigMatrix(rig), head);
    const turned = turnAbout(rig, [before[12], before[13], before[14]], 30);
    const after = multiply(rigMatrix(turned), head);
    close([after[12], after[13], after[14]], [before[12], before[13], before[14]]);
    expect(headingOf(after) - headingOf(before)).toBeCloseTo(30, 4);
  });
});

describe('thumbstick locomotion', () => {
  const rig: Rig = { position: [0, 0, 0], yaw: 0 };

  it('left stick forward moves along the heading at the set speed, sideways to its right; the deadzone holds still', () => {
    const loco = new Locomotion();
    const fwd = loco.step(rig, { move: [0, -1], turn: 0 }, 90, [0, 1.6, 0], 0.5);
    close(fwd.position, [DEFAULT_LOCOMOTION.speed * 0.5, 0, 0]); // heading 90: +X
    const right = loco.step(rig, { move: [1, 0], turn: 0 }, 0, [0, 1.6, 0], 1);
    close(right.position, [DEFAULT_LOCOMOTION.speed, 0, 0]);
    expect(loco.step(rig, { move: [0.1, -0.05], turn: 0 }, 0, [0, 1.6, 0], 1)).toBe(rig);
    const half = loco.step(rig, { move: [0, -0.575], turn: 0 }, 0, [0, 1.6, 0], 1);
    close(half.position, [0, 0, -DEFAULT_LOCOMOTION.speed * 0.5]);
  });

  it('right stick snap-turns once per push, re-armed after it returns to the centre', () => {
    const loco = new Locomotion();
    const head: [number, number, number] = [0, 1.6, 0];
    let r = loco.step(rig, { move: [0, 0], turn: 0.9 }, 0, head, 0.016);
    expect(r.yaw).toBe(30);
    r = loco.step(r, { move: [0, 0], turn: 1 }, 30, head, 0.016); // still held: no second turn
    expect(r.yaw).toBe(30);
    r = loco.step(r, { move: [0, 0], turn: 0.5 }, 30, head, 0.016); // between off and on: still not armed
    r = loco.step(r, { move: [0, 0], turn: -0.9 }, 30, head, 0.016);
    expect(r.yaw).toBe(30);
    r = loco.step(r, { move: [0, 0], turn: 0.1 }, 30, head, 0.016);
    r = loco.step(r, { move: [0, 0], turn: -0.9 }, 30, head, 0.016);
    expect(r.yaw).toBe(0);
    // about the head: a head away from the rig origin stays put
    const off: [number, number, number] = [1, 1.6, 0];
    const l2 = new Locomotion();
    const t = l2.step(rig, { move: [0, 0], turn: 1 }, 0, off, 0.016);
    close(transformPoint(rigMatrix(t), [1, 1.6, 0]), off);
  });
});
