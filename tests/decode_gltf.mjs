// Load GLB files with three.js's GLTFLoader (MeshoptDecoder registered) and print what a
// three.js client would draw, as JSON: one entry per file, a list of meshes (one per glTF
// primitive, in order), each with its material and its decoded attributes, positions in world
// coordinates (the node's translation and scale applied, in float64).
// Usage: node decode_gltf.mjs FILE...
// Output: [{"file", "meshes": [{"material": {"name", "color", "opacity", "transparent",
//   "roughness", "metalness", "side"}, "positions", "normals", "indices", "materialIds",
//   "node", "targetNames", "morphPositions"}]}]
// node: the name of the glTF node (null if none); targetNames: the morph target names three.js
// read (extras.targetNames), in target order; morphPositions: per target, the decoded POSITION
// displacements in world units (the node's scale applied, no translation), or [] without targets.
import { readFile } from "node:fs/promises";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";
import { MeshoptDecoder } from "three/examples/jsm/libs/meshopt_decoder.module.js";

function flat(attribute, transform) {
  if (!attribute) return null;
  const out = [];
  const v = new THREE.Vector3();
  for (let i = 0; i < attribute.count; i++) {
    if (attribute.itemSize === 1) {
      out.push(attribute.getX(i));
      continue;
    }
    v.fromBufferAttribute(attribute, i);
    if (transform) v.applyMatrix4(transform);
    out.push(v.x, v.y, v.z);
  }
  return out;
}

// A glTF node with several primitives becomes a Group of Meshes named after the node; a node
// with one primitive becomes the Mesh itself.
function nodeName(object) {
  const owner = object.parent && object.parent.isGroup ? object.parent : object;
  return owner.name || null;
}

function targetNames(object) {
  const dictionary = object.morphTargetDictionary || {};
  const names = [];
  for (const [name, index] of Object.entries(dictionary)) names[index] = name;
  return names;
}

async function decode(file) {
  const data = await readFile(file);
  const buffer = data.buffer.slice(data.byteOffset, data.byteOffset + data.byteLength);
  const loader = new GLTFLoader();
  loader.setMeshoptDecoder(MeshoptDecoder);
  const gltf = await loader.parseAsync(buffer, "");
  gltf.scene.updateMatrixWorld(true);
  const meshes = [];
  gltf.scene.traverse((object) => {
    if (!object.isMesh) return;
    const geometry = object.geometry;
    const material = object.material;
    const linear = object.matrixWorld.clone().setPosition(0, 0, 0);
    meshes.push({
      material: {
        name: material.name,
        color: material.color.toArray(),
        opacity: material.opacity,
        transparent: material.transparent,
        roughness: material.roughness,
        metalness: material.metalness,
        side: material.side,
      },
      positions: flat(geometry.getAttribute("position"), object.matrixWorld),
      normals: flat(geometry.getAttribute("normal"), null),
      indices: geometry.index ? Array.from(geometry.index.array) : null,
      materialIds: flat(geometry.getAttribute("_material"), null),
      node: nodeName(object),
      targetNames: targetNames(object),
      morphPositions: (geometry.morphAttributes.position || []).map((attribute) =>
        flat(attribute, linear),
      ),
    });
  });
  return { file, meshes };
}

await MeshoptDecoder.ready;
const results = [];
for (const file of process.argv.slice(2)) {
  results.push(await decode(file));
}
process.stdout.write(JSON.stringify(results) + "\n");
