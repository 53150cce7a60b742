// Validate glTF files with the Khronos glTF validator; print one JSON report summary per file.
// Usage: node validate.mjs FILE...
import { readFileSync } from "node:fs";
import validator from "gltf-validator";

const out = [];
for (const file of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(readFileSync(file)), {
    uri: file,
    maxIssues: 100,
    // embedded data only: anything else would be a fault of ours
    externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
  });
  out.push({
    file,
    validatorVersion: report.validatorVersion,
    numErrors: report.issues.numErrors,
    numWarnings: report.issues.numWarnings,
    numInfos: report.issues.numInfos,
    numHints: report.issues.numHints,
    messages: report.issues.messages,
  });
}
console.log(JSON.stringify(out));
