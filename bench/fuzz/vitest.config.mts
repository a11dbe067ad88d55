import { defineConfig } from 'vitest/config';

// the fuzz bench only (`make fuzz`): long runs, one file at a time, nothing from `make test`
export default defineConfig({
  test: { include: ['bench/fuzz/*.fuzz.ts'], environment: 'node', fileParallelism: false },
});
