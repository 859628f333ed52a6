// Validate glTF files with the Khronos glTF-Validator and print one JSON report per file.
// Usage: node validate_gltf.mjs [--external] FILE...   Output: a JSON array of
// {"file", "errors", "warnings", "infos", "hints", "messages": [{"code", "severity", "message", "pointer"}],
//  "info": the validator's summary of the asset (totalNodeCount, drawCallCount, extensions...)}
// External resources (images, buffers by URI) are refused unless --external is given: then each
// URI is read from disk relative to its file's directory, as a client resolves it against the
// file's URL, and the validator checks what it reads (a missing file is an error).
import { readFile } from "node:fs/promises";
import { basename, dirname, resolve } from "node:path";
import validator from "gltf-validator";

const SEVERITY = ["error", "warning", "info", "hint"];

async function validate(file, external) {
  const data = new Uint8Array(await readFile(file));
  const readExternal = async (uri) =>
    new Uint8Array(await readFile(resolve(dirname(file), decodeURIComponent(uri))));
  const report = await validator.validateBytes(data, {
    uri: basename(file),
    maxIssues: 100,
    externalResourceFunction: external
      ? readExternal
      : () => Promise.reject(new Error("external resources are not allowed")),
  });
  const issues = report.issues;
  return {
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map((m) => ({
      code: m.code,
      severity: SEVERITY[m.severity],
      message: m.message,
      pointer: m.pointer ?? "",
    })),
    info: report.info ?? {},
  };
}

const args = process.argv.slice(2);
const external = args[0] === "--external";
const reports = [];
for (const file of external ? args.slice(1) : args) {
  reports.push(await validate(file, external));
}
process.stdout.write(JSON.stringify(reports) + "\n");
