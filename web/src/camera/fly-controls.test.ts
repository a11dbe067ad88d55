import { describe, expect, it } from 'vitest';
import type { CameraPose } from './camera';
import { DEFAULT_FLY, stepPose, type FlyInput } from './fly-controls';
import { readViewFragment, withPose } from './view-fragment';

const still: FlyInput = { forward: 0, right: 0, up: 0, fast: false, lookX: 0, lookY: 0 };
const origin: CameraPose = { position: [0, 0, 0], yaw: 0, pitch: 0, fovY: 60 };
const close = (a: number[], b: number[]) => a.forEach((v, i) => expect(v).toBeCloseTo(b[i], 9));

describe('stepPose (free flight)', () => {
  it('forward at yaw 0 is -Z, at yaw 90 is +X; right is the camera right; up is world up', () => {
    close(stepPose(origin, { ...still, forward: 1 }, 1).position, [0, 0, -DEFAULT_FLY.speed]);
    close(stepPose({ ...origin, yaw: 90 }, { ...still, forward: 1 }, 1).position, [DEFAULT_FLY.speed, 0, 0]);
    close(stepPose(origin, { ...still, right: 1 }, 1).position, [DEFAULT_FLY.speed, 0, 0]);
    close(stepPose({ ...origin, pitch: 60 }, { ...still, up: 1 }, 1).position, [0, DEFAULT_FLY.speed, 0]);
  });

  it('flies along the view when pitched, faster with shift', () => {
    const p = stepPose({ ...origin, pitch: 30 }, { ...still, forward: 1, fast: true }, 0.5).position;
    const d = 0.5 * DEFAULT_FLY.speed * DEFAULT_FLY.fastFactor;
    close(p, [0, d * Math.sin(Math.PI / 6), -d * Math.cos(Math.PI / 6)]);
  });

  it('does not depend on the frame rate', () => {
    let many = origin;
    for (let i = 0; i < 50; i++) many = stepPose(many, { ...still, forward: 1, right: -1 }, 0.01);
    close(many.position, stepPose(origin, { ...still, forward: 1, right: -1 }, 0.5).position);
  });

  it('looks: right turns towards +X, down looks down, pitch stops at 89 degrees, yaw wraps', () => {
    const p = stepPose(origin, { ...still, lookX: 50, lookY: 30 }, 0.016);
    expect(p.yaw).toBeCloseTo(50 * DEFAULT_FLY.lookDegreesPerPixel);
    expect(p.pitch).toBeCloseTo(-30 * DEFAULT_FLY.lookDegreesPerPixel);
    expect(stepPose(origin, { ...still, lookY: -10_000 }, 0).pitch).toBe(89);
    expect(stepPose({ ...origin, yaw: 179 }, { ...still, lookX: 10 }, 0).yaw).toBeCloseTo(-179);
    expect(p.position).toEqual([0, 0, 0]);
  });
});

describe('the view fragment', () => {
  it('reads the pose and ui=0', () => {
    expect(readViewFragment('#cam=1,2,3,10,-5,70&ui=0')).toEqual({ pose: { position: [1, 2, 3], yaw: 10, pitch: -5, fovY: 70 }, showUi: false });
    expect(readViewFragment('')).toEqual({ pose: null, showUi: true });
  });

  it('rewrites the camera and keeps every other parameter', () => {
    const pose = { position: [0.5, -1, 2.25] as [number, number, number], yaw: 12.345, pitch: 0, fovY: 60 };
    expect(withPose('#ui=0&cam=0,0,0,0,0,60', pose)).toBe('#cam=0.5,-1,2.25,12.35,0,60&ui=0');
    expect(withPose('', pose)).toBe('#cam=0.5,-1,2.25,12.35,0,60');
  });
});
