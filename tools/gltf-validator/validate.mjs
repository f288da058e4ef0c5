// Validate one .glb/.gltf with the Khronos glTF validator and print its report as JSON on stdout.
// Usage: node validate.mjs FILE.glb   (exit 0: no errors, 1: errors in the file, 2: could not validate)
import { readFile } from "node:fs/promises";
import { validateBytes } from "gltf-validator";

const path = process.argv[2];
if (!path) {
  console.error("usage: node validate.mjs FILE.glb");
  process.exit(2);
}
try {
  const report = await validateBytes(new Uint8Array(await readFile(path)), { uri: path, maxIssues: 100 });
  console.log(JSON.stringify(report, null, 2));
  process.exit(report.issues.numErrors > 0 ? 1 : 0);
} catch (error) {
  console.error(`could not validate ${path}: ${error}`);
  process.exit(2);
}
