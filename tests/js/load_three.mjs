// Load a .glb / .gltf with three.js's GLTFLoader, as a web viewer would, and print what it made
// of it as JSON: per mesh its world-space bounding box, mean normal and material.
// Usage: node load_three.mjs FILE
import { readFileSync } from "node:fs";
import * as THREE from "three";
import { GLTFLoader } from "three/examples/jsm/loaders/GLTFLoader.js";

// Node has no DOM to decode images into: a texture's pixels are not needed here, only that
// the material refers to one, so images "decode" to an empty bitmap of their declared kind.
globalThis.self = globalThis;
globalThis.createImageBitmap = async () => ({ width: 1, height: 1, close() {} });
// FileLoader (the .gltf's data URI) reports progress with the browser's ProgressEvent.
globalThis.ProgressEvent ??= class ProgressEvent extends Event {
  constructor(type, init = {}) {
    super(type);
    Object.assign(this, init);
  }
};

const file = process.argv[2];
const bytes = readFileSync(file);
const data = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const input = file.endsWith(".gltf") ? new TextDecoder().decode(data) : data;

new GLTFLoader().parse(
  input,
  "",
  (gltf) => {
    gltf.scene.updateMatrixWorld(true);
    const meshes = [];
    gltf.scene.traverse((obj) => {
      if (!obj.isMesh) return;
      const box = new THREE.Box3().setFromObject(obj);
      const normal = obj.geometry.getAttribute("normal");
      const mean = new THREE.Vector3();
      const n = new THREE.Vector3();
      const toWorld = new THREE.Matrix3().getNormalMatrix(obj.matrixWorld);
      for (let i = 0; i < normal.count; i++) {
        mean.add(n.fromBufferAttribute(normal, i).applyMatrix3(toWorld));
      }
      mean.divideScalar(normal.count);
      const m = obj.material;
      meshes.push({
        vertices: obj.geometry.getAttribute("position").count,
        min: box.min.toArray(),
        max: box.max.toArray(),
        mean_normal: mean.toArray(),
        material: {
          type: m.type,
          metalness: m.metalness,
          roughness: m.roughness,
          color: m.color.toArray(),
          map: m.map !== null,
          vertexColors: m.vertexColors,
          side: m.side,
        },
      });
    });
    console.log(JSON.stringify({ meshes }));
  },
  (err) => {
    console.error(String(err && err.stack ? err.stack : err));
    process.exit(1);
  },
);
