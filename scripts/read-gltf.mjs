#!/usr/bin/env node
// Reads a glTF/GLB with glTF-Transform (npm @gltf-transform/core and /extensions, installed by
// scripts/test.sh into .tools/node_modules): an independent decoder for the tests, including
// KHR_mesh_quantization and EXT_meshopt_compression (meshoptimizer's own decoder from npm).
// Prints one JSON object: {"extensionsRequired": [...], "vertices": N, "triangles": N,
// "positions": [x, y, z, ...] in world space (node transforms applied), "normals": [...],
// "colors": [r, g, b, ...] (COLOR_0 decoded to floats, linear; empty without it)}.
// Exit code 2 when the packages are missing.
import path from "node:path";
import { fileURLToPath, pathToFileURL } from "node:url";

const here = path.dirname(fileURLToPath(import.meta.url));
const tools = path.join(here, "..", ".tools", "node_modules");
async function load(name) {
  try {
    return await import(pathToFileURL(path.join(tools, name, "dist", "index.js")).href);
  } catch (e) {
    try {
      return await import(name);
    } catch (e2) {
      console.error(`${name} is not installed (run scripts/test.sh): ${e2.message}`);
      process.exit(2);
    }
  }
}

const file = process.argv[2];
if (!file) {
  console.error("usage: read-gltf.mjs FILE.glb");
  process.exit(2);
}
const core = await load("@gltf-transform/core");
const ext = await load("@gltf-transform/extensions");
let meshopt;
try {
  meshopt = await import(pathToFileURL(path.join(tools, "meshoptimizer", "index.module.js")).href);
} catch (e) {
  meshopt = await import("meshoptimizer").catch(() => null);
}
const io = new core.NodeIO().registerExtensions(ext.ALL_EXTENSIONS);
if (meshopt) {
  await meshopt.MeshoptDecoder.ready;
  io.registerDependencies({ "meshopt.decoder": meshopt.MeshoptDecoder });
}
const doc = await io.read(file);
const root = doc.getRoot();
const positions = [], normals = [], colors = [];
let vertices = 0, triangles = 0;
for (const node of root.listNodes()) {
  const mesh = node.getMesh();
  if (!mesh) continue;
  const m = node.getWorldMatrix();
  for (const prim of mesh.listPrimitives()) {
    const p = prim.getAttribute("POSITION"), n = prim.getAttribute("NORMAL"), c = prim.getAttribute("COLOR_0");
    const idx = prim.getIndices();
    vertices += p.getCount();
    triangles += (idx ? idx.getCount() : p.getCount()) / 3;
    const v = [0, 0, 0];
    for (let i = 0; i < p.getCount(); i++) {
      p.getElement(i, v);
      positions.push(m[0] * v[0] + m[4] * v[1] + m[8] * v[2] + m[12], m[1] * v[0] + m[5] * v[1] + m[9] * v[2] + m[13], m[2] * v[0] + m[6] * v[1] + m[10] * v[2] + m[14]);
      if (n) {
        n.getElement(i, v);
        normals.push(v[0], v[1], v[2]);
      }
      if (c) {
        const rgba = [0, 0, 0, 0];
        c.getElement(i, rgba);
        colors.push(rgba[0], rgba[1], rgba[2]);
      }
    }
  }
}
const required = root.listExtensionsRequired().map((e) => e.extensionName);
console.log(JSON.stringify({ extensionsRequired: required, vertices, triangles, positions, normals, colors }));
