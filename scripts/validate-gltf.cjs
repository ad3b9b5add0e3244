#!/usr/bin/env node
// Validates glTF/GLB files with the Khronos glTF-Validator (npm `gltf-validator`, installed by
// scripts/test.sh into .tools/node_modules) and prints one JSON line per file:
//   {"file": ..., "errors": N, "warnings": N, "infos": N, "hints": N, "messages": [...]}
// Exit code: 0 when every file has zero errors and zero warnings, 1 otherwise, 2 on usage errors.
"use strict";
const fs = require("fs");
const path = require("path");

let validator;
try {
  validator = require(path.join(__dirname, "..", ".tools", "node_modules", "gltf-validator"));
} catch (e) {
  try {
    validator = require("gltf-validator");
  } catch (e2) {
    console.error("gltf-validator is not installed (run scripts/test.sh, or npm install --prefix .tools gltf-validator)");
    process.exit(2);
  }
}

async function main() {
  const files = process.argv.slice(2);
  if (files.length === 0) {
    console.error("usage: validate-gltf.cjs FILE.glb...");
    process.exit(2);
  }
  let ok = true;
  for (const file of files) {
    const bytes = new Uint8Array(fs.readFileSync(file));
    const report = await validator.validateBytes(bytes, { uri: path.basename(file), maxIssues: 100 });
    const issues = report.issues;
    const line = {
      file,
      errors: issues.numErrors,
      warnings: issues.numWarnings,
      infos: issues.numInfos,
      hints: issues.numHints,
      messages: issues.messages.map((m) => `${["error", "warning", "info", "hint"][m.severity]} ${m.code}: ${m.message} (${m.pointer || ""})`),
      validatorVersion: report.validatorVersion,
    };
    console.log(JSON.stringify(line));
    if (issues.numErrors > 0 || issues.numWarnings > 0) ok = false;
  }
  process.exit(ok ? 0 : 1);
}

main().catch((e) => {
  console.error(String(e && e.stack ? e.stack : e));
  process.exit(2);
});
