// Khronos glTF-Validator (npm gltf-validator, pinned in package.json) on .glb files given as arguments;
// prints one JSON report per file, one per line (tests/test_gltf.py reads them).
import { readFileSync } from "node:fs";
import validator from "gltf-validator";

for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(path)), { maxIssues: 0 });
  console.log(JSON.stringify({ file: path, validatorVersion: report.validatorVersion, issues: report.issues }));
}
