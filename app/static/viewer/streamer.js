// Chunk streaming around a camera, as a game client does it.
//
// Every STREAM_INTERVAL_MS the streamer computes the chunks it wants: the columns whose centre
// lies within the view distance (horizontally) of the camera, in a vertical band around the
// camera's height clipped to the preset's bounds, each walked down from the sky to its surface
// (see ``wanted``). It ranks the missing ones by distance, in-view
// chunks first (a chunk outside the frustum counts OUT_OF_VIEW_FACTOR times as far), and keeps at
// most MAX_IN_FLIGHT requests running. A request whose chunk fell out of range is aborted
// (AbortController); a loaded chunk beyond the view distance plus HYSTERESIS_CHUNKS is removed
// from the scene and its geometry disposed, so memory stays bounded however far one flies.
// Requests use the browser's HTTP cache as the service's headers allow (immutable, ETag).
//
// With level of detail (``lod`` given: the service has the LOD chunk routes) and a view beyond
// RING0_BLOCKS, the columns are those of the ring layout (horizon.js): each at its level, the
// faces whose neighbour is one level finer showing their transition part (the node
// ``transition<face>``) with that face's morph weight 1 on every mesh of the chunk, the other
// faces hidden with weight 0; a chunk whose column left the layout, or changed level, unloads.
// With the column index (``index``), a column's chunks are those its ``surface`` range lists
// (no walk); without it, the walk below at the column's level.
//
// Block meshes (``blocks``): each GLB is parsed with its URL as the base, so the relative URIs
// of its textures resolve to the service's texture route (the browser's cache answers them
// after the first chunk: they are immutable). Materials are shared by name, as a game shares
// its block materials: the first chunk's material called ``grass_top`` (and its texture) serves
// every later chunk's, whose own copies are disposed. A block GLB has no normals (GLTFLoader
// shades it flat, exact for cubes) and carries each corner's ambient occlusion as ``_AO``
// (0 most occluded .. 3 open): the viewer turns it into grey vertex colours (``AO_LEVELS``),
// which the shared materials multiply with their textures.

import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { RING0_BLOCKS, columns, finerFaces, squares } from './horizon.js';

export const AO_LEVELS = [0.4, 0.6, 0.8, 1.0];
// The brightness of AO levels 0..3 (worldgen.mesh.blocks.AO_LEVELS).
export const MAX_IN_FLIGHT = 6;
// Chromium opens six HTTP/1.1 connections per host: more requests would only queue inside the
// browser, where they can no longer be reordered when the camera moves.
export const STREAM_INTERVAL_MS = 100;
// How often the wanted set is recomputed: ten times a second follows a flying camera.
const HYSTERESIS_CHUNKS = 1;
// Chunks are kept (and requests left running) one chunk beyond the view distance, so a camera
// going back and forth across a boundary does not reload the same chunks.
const OUT_OF_VIEW_FACTOR = 3;
// Outside the frustum a chunk ranks as if three times as far: in-view first, but the chunks
// right behind the camera still come before the horizon.
const NEAR_CHUNKS = 1.5;
// Chunks this close (in chunk sizes) count as in view whatever the frustum says: turning around
// must not show holes.
const SURFACE_DEPTH_CHUNKS = 3;
// A column is followed at most three chunks (96 blocks) below its first mesh: deep enough for
// cliffs and valley sides, short of the caves that nobody sees from above.
const BOTTOM_TOUCH_BLOCKS = 0.01;
// A mesh whose lowest (highest) point is this close to its chunk's bottom (top) face goes on
// below (above) it.
const START_ABOVE_NEIGHBOURS = 2;
// A column's walk starts two chunks above its neighbours' highest mesh: the terrain would have
// to rise 64 blocks over 32 to hide above that (and a start chunk whose mesh reaches its top
// face makes the walk climb).
const NEIGHBOURS = [[1, 0], [-1, 0], [0, 1], [0, -1]];
const DEFAULT_RETRY_MS = 1000;
// Wait before retrying a 503 without Retry-After.
const MESHOPT_EXTENSION = 'EXT_meshopt_compression';
const GLB_HEADER_BYTES = 20; // magic, version, length, then the JSON chunk's length and type
const FACES = ['-x', '+x', '-y', '+y', '-z', '+z'];
const PART_FACES = new Map(FACES.map((face) => [`transition${face}`, face]));
// LOD GLB nodes transition-x, transition+x, ... (three.js names their meshes transition-x_1, ...)

/** The key of chunk (lod, cx, cy, cz): ``cx,cy,cz`` at level 0, ``lod/cx,cy,cz`` above. */
export function chunkKey(lod, cx, cy, cz) {
  return lod === 0 ? `${cx},${cy},${cz}` : `${lod}/${cx},${cy},${cz}`;
}

/** The key of column (lod, cx, cz). */
function columnKey(lod, cx, cz) {
  return `${lod}/${cx},${cz}`;
}

/** Whether a GLB's JSON lists ``extension`` in extensionsRequired (read without parsing it all). */
export function glbRequires(buffer, extension) {
  if (buffer.byteLength < GLB_HEADER_BYTES) return false;
  const view = new DataView(buffer);
  const jsonLength = view.getUint32(12, true);
  const text = new TextDecoder().decode(new Uint8Array(buffer, GLB_HEADER_BYTES, jsonLength));
  const required = JSON.parse(text).extensionsRequired || [];
  return required.includes(extension);
}

export class ChunkStreamer {
  /**
   * scene: THREE.Scene to add chunks to; material: shared material for GLBs without one;
   * urlOf(lod, cx, cy, cz): the chunk's URL; bounds: {chunkSize, minY, maxY} (blocks);
   * viewDistance, bandBelow, bandAbove: blocks; lod: whether the LOD chunk routes exist;
   * index: a ColumnIndex (column_index.js) or null; blocks: whether the GLBs are block meshes.
   */
  constructor({
    scene, material, urlOf, bounds, viewDistance, bandBelow, bandAbove, lod = false, index = null,
    blocks = false,
  }) {
    this.blocks = blocks;
    this.blockMaterials = new Map(); // glTF material name -> the material every chunk shares
    this.scene = scene;
    this.material = material;
    this.urlOf = urlOf;
    this.rings = lod && viewDistance > RING0_BLOCKS; // the ring layout, else LOD 0 in a disc
    this.index = index;
    this.layout = new Map(); // ring layout: column key -> faces with a finer neighbour ("-x,+z")
    this.bounds = bounds;
    this.viewDistance = viewDistance;
    this.bandBelow = bandBelow;
    this.bandAbove = bandAbove;
    this.loader = new GLTFLoader();
    this.meshoptReady = null;
    this.entries = new Map(); // key -> {lod, cx, cy, cz, state, controller, object, retryAt}
    this.sceneVersion = 0; // counts meshes added to and removed from the scene
    this.tops = new Map(); // column key -> cy of the highest chunk with a mesh found in it
    this.lastUpdate = -Infinity;
    this.pendingColumns = 0;
    this.frustum = new THREE.Frustum();
    this.matrix = new THREE.Matrix4();
    this.box = new THREE.Box3();
    this.counters = {
      wanted: 0, missing: 0, loaded: 0, withMesh: 0, inFlight: 0, requested: 0, received: 0,
      aborted: 0, unloaded: 0, retried: 0, errors: 0, bytesDecoded: 0, triangles: 0, meshopt: 0,
      xcache: {}, complete: false, firstMeshAt: null, completeAt: null, lastError: null,
      discarded: 0, lodLoaded: {}, transitionsShown: 0,
    };
  }

  /** Drop everything (a new world): abort requests, unload chunks, reset the counters' view. */
  clear() {
    for (const [key, entry] of this.entries) this.drop(key, entry);
    for (const shared of this.blockMaterials.values()) {
      shared.map?.dispose();
      shared.dispose();
    }
    this.blockMaterials.clear();
    this.tops.clear();
    this.counters.complete = false;
    this.counters.completeAt = null;
    this.lastUpdate = -Infinity;
  }

  /** Call every frame; does its work every STREAM_INTERVAL_MS. */
  update(camera, now) {
    if (now - this.lastUpdate < STREAM_INTERVAL_MS) return;
    this.lastUpdate = now;
    camera.updateMatrixWorld();
    this.matrix.multiplyMatrices(camera.projectionMatrix, camera.matrixWorldInverse);
    this.frustum.setFromProjectionMatrix(this.matrix);
    const wanted = this.wanted(camera.position);
    this.release(camera.position, new Set(wanted.map((chunk) => chunk.key)));
    const missing = [];
    let waiting = 0;
    for (const chunk of wanted) {
      const entry = this.entries.get(chunk.key);
      if (entry === undefined || (entry.state === 'waiting' && entry.retryAt <= now)) {
        missing.push(chunk);
      } else if (entry.state === 'waiting') {
        waiting += 1;
      }
    }
    missing.sort((a, b) => a.rank - b.rank);
    this.counters.wanted = wanted.length;
    this.counters.missing = missing.length + waiting + this.pendingColumns;
    for (const chunk of missing) {
      if (this.counters.inFlight >= MAX_IN_FLIGHT) break;
      this.load(chunk);
    }
    const complete = this.counters.missing === 0 && this.counters.inFlight === 0;
    if (complete && !this.counters.complete) this.counters.completeAt = now;
    this.counters.complete = complete;
  }

  /** The chunks to show around ``position``, each with its rank (lower loads first).
   *
   * Without the column index each column is walked down one chunk at a time (the next is
   * wanted once the one above has loaded): through sky, into the first chunk with a mesh, and
   * on down only while the mesh reaches the chunk's bottom face (a slope or cliff going on
   * below), at most SURFACE_DEPTH_CHUNKS below the first mesh. So a flying camera never asks
   * for the rock and caves under the surface. The walk starts at the top of the band, or
   * START_ABOVE_NEIGHBOURS chunks above the highest mesh of a neighbouring column when one is
   * known, and climbs while the chunks it starts in have meshes reaching their top face. With
   * the index, a column's chunks are its surface range (a column whose range is not known yet
   * waits for it). The columns next to the camera's get the whole band (the camera may be in
   * a cave).
   */
  wanted(position) {
    const n = this.bounds.chunkSize;
    const chunks = [];
    const camX = Math.floor(position.x / n);
    const camZ = Math.floor(position.z / n);
    this.pendingColumns = 0; // waiting for the index: the view is not complete
    for (const [lod, cx, cz] of this.columnsAround(position)) {
      const side = n * 2 ** lod;
      const dx = (cx + 0.5) * side - position.x;
      const dz = (cz + 0.5) * side - position.z;
      const want = (cy) => {
        const dy = (cy + 0.5) * side - position.y;
        const distance = Math.sqrt(dx * dx + dy * dy + dz * dz);
        this.box.min.set(cx * side, cy * side, cz * side);
        this.box.max.set((cx + 1) * side, (cy + 1) * side, (cz + 1) * side);
        const inView = distance < NEAR_CHUNKS * side || this.frustum.intersectsBox(this.box);
        const rank = inView ? distance : distance * OUT_OF_VIEW_FACTOR;
        const key = chunkKey(lod, cx, cy, cz);
        chunks.push({ key, lod, cx, cy, cz, rank });
        return this.entries.get(key);
      };
      const [low, high] = this.band(position, lod);
      if (lod === 0 && Math.abs(cx - camX) <= 1 && Math.abs(cz - camZ) <= 1) {
        for (let cy = high; cy >= low; cy--) want(cy);
        continue;
      }
      const range = this.index === null ? false : this.index.range(lod, cx, cz);
      if (range === undefined) { // asked for; the column waits for its range
        this.pendingColumns += 1;
        continue;
      }
      if (range !== false) {
        for (let cy = range.max; cy >= range.min; cy--) want(cy);
        continue;
      }
      this.walk(lod, cx, cz, low, high, want);
    }
    return chunks;
  }

  /** The columns [lod, cx, cz] around ``position``: the ring layout (recording each column's
   * faces with a finer neighbour in ``layout``), or the LOD-0 columns whose centre is within
   * the view distance. */
  columnsAround(position) {
    const n = this.bounds.chunkSize;
    const radius = this.viewDistance;
    if (this.rings) {
      const x = Math.floor(position.x);
      const z = Math.floor(position.z);
      const rings = squares(x, z, radius, n);
      const layout = columns(x, z, radius, n, rings);
      const faces = new Map(layout.map((c) => [columnKey(...c), finerFaces(rings, c, n).join(',')]));
      if (!sameMap(faces, this.layout)) {
        this.layout = faces;
        for (const entry of this.entries.values()) this.applyFaces(entry);
      }
      return layout;
    }
    const reach = Math.ceil(radius / n);
    const camX = Math.floor(position.x / n);
    const camZ = Math.floor(position.z / n);
    const out = [];
    for (let cz = camZ - reach; cz <= camZ + reach; cz++) {
      for (let cx = camX - reach; cx <= camX + reach; cx++) {
        const dx = (cx + 0.5) * n - position.x;
        const dz = (cz + 0.5) * n - position.z;
        if (dx * dx + dz * dz <= radius * radius) out.push([0, cx, cz]);
      }
    }
    return out;
  }

  /** The lowest and highest cy a column of level ``lod`` is walked through: the band around
   * the camera at level 0, the world's whole height above (far columns are seen from above). */
  band(position, lod) {
    const side = this.bounds.chunkSize * 2 ** lod;
    const minCy = Math.floor(this.bounds.minY / side);
    const maxCy = Math.floor((this.bounds.maxY - 1) / side);
    if (lod > 0) return [minCy, maxCy];
    return [
      Math.max(minCy, Math.floor((position.y - this.bandBelow) / side)),
      Math.min(maxCy, Math.floor((position.y + this.bandAbove) / side)),
    ];
  }

  /** Walk column (lod, cx, cz) down from the sky (see ``wanted``); ``want(cy)`` wants a chunk
   * and returns its entry. */
  walk(lod, cx, cz, low, high, want) {
    const start = Math.max(low, Math.min(high, this.startOf(lod, cx, cz, high)));
    let top = null;
    for (let cy = start + 1; cy <= high; cy++) { // climb while the surface goes on above
      const below = this.entries.get(chunkKey(lod, cx, cy - 1, cz));
      if (below?.state !== 'loaded' || below.object === null || !below.touchesTop) break;
      const entry = want(cy);
      if (entry?.state !== 'loaded') break;
      if (entry.object !== null) top = cy;
    }
    let firstMesh = null;
    for (let cy = start; cy >= low; cy--) {
      const entry = want(cy);
      if (entry === undefined || entry.state !== 'loaded') break; // wait for it
      if (entry.object !== null && firstMesh === null) firstMesh = cy;
      if (firstMesh !== null) {
        const deeper = entry.object !== null && entry.touchesBottom;
        if (!deeper || firstMesh - cy >= SURFACE_DEPTH_CHUNKS) break;
      }
    }
    if (top !== null || firstMesh !== null) this.tops.set(columnKey(lod, cx, cz), top ?? firstMesh);
  }

  /** Where column (lod, cx, cz)'s walk starts: above its neighbours' surface, or at ``high``. */
  startOf(lod, cx, cz, high) {
    let start = null;
    for (const [ox, oz] of NEIGHBOURS) {
      const top = this.tops.get(columnKey(lod, cx + ox, cz + oz));
      if (top !== undefined) start = Math.max(start ?? -Infinity, top + START_ABOVE_NEIGHBOURS);
    }
    return start ?? high;
  }

  /** Abort requests and unload chunks that are out of range of ``position``: beyond the view
   * distance plus HYSTERESIS_CHUNKS, or outside the band and not ``wanted`` (a key set: the
   * column index may list chunks outside the band) (the disc); in a column that is not in the
   * ring layout at its level (rings). */
  release(position, wanted) {
    const n = this.bounds.chunkSize;
    if (this.rings) {
      for (const [key, entry] of this.entries) {
        if (!this.layout.has(columnKey(entry.lod, entry.cx, entry.cz))) this.drop(key, entry);
      }
      for (const column of this.tops.keys()) if (!this.layout.has(column)) this.tops.delete(column);
      return;
    }
    const keep = this.viewDistance + HYSTERESIS_CHUNKS * n;
    const low = Math.floor((position.y - this.bandBelow) / n) - HYSTERESIS_CHUNKS;
    const high = Math.floor((position.y + this.bandAbove) / n) + HYSTERESIS_CHUNKS;
    for (const [key, entry] of this.entries) {
      const dx = (entry.cx + 0.5) * n - position.x;
      const dz = (entry.cz + 0.5) * n - position.z;
      const outside = entry.cy < low || entry.cy > high;
      if (dx * dx + dz * dz > keep * keep || (outside && !wanted.has(key))) {
        this.drop(key, entry);
      }
    }
    for (const column of this.tops.keys()) {
      const [cx, cz] = column.split('/')[1].split(',').map(Number);
      const dx = (cx + 0.5) * n - position.x;
      const dz = (cz + 0.5) * n - position.z;
      if (dx * dx + dz * dz > keep * keep) this.tops.delete(column);
    }
  }

  /** Show the transition parts of ``entry``'s faces whose neighbour is finer (the layout's),
   * with those faces' morph weights 1; hide the others, weights 0. */
  applyFaces(entry) {
    if (entry.state !== 'loaded' || entry.object === null || entry.lod === 0) return;
    const faces = (this.layout.get(columnKey(entry.lod, entry.cx, entry.cz)) ?? '').split(',');
    const wanted = faces.filter((f) => f !== '').join(',');
    if (entry.faces === wanted) return;
    const before = entry.faces === undefined ? [] : entry.faces.split(',');
    entry.faces = wanted;
    for (const face of FACES) {
      const on = faces.includes(face);
      const part = entry.parts[face];
      if (part !== undefined) {
        part.visible = on;
        this.counters.transitionsShown += (on ? 1 : 0) - (before.includes(face) ? 1 : 0);
      }
      for (const mesh of entry.meshes) {
        const target = mesh.morphTargetDictionary?.[face];
        if (target !== undefined) mesh.morphTargetInfluences[target] = on ? 1 : 0;
      }
    }
    this.sceneVersion += 1;
  }

  drop(key, entry) {
    this.entries.delete(key);
    if (entry.state === 'loading') {
      entry.controller.abort();
    } else if (entry.state === 'loaded') {
      this.counters.loaded -= 1;
      this.counters.unloaded += 1;
      this.counters.lodLoaded[entry.lod] -= 1;
      if (entry.object !== null) {
        this.counters.transitionsShown -= (entry.faces ?? '').split(',')
          .filter((f) => f !== '' && entry.parts[f] !== undefined).length;
        this.counters.withMesh -= 1;
        this.counters.triangles -= entry.triangles;
        this.scene.remove(entry.object);
        this.sceneVersion += 1;
        dispose(entry.object, this.material, this.blockMaterials);
      }
    }
  }

  async load(chunk) {
    const entry = { ...chunk, state: 'loading', controller: new AbortController(), object: null };
    this.entries.set(chunk.key, entry);
    this.counters.inFlight += 1;
    this.counters.requested += 1;
    const current = () => this.entries.get(chunk.key) === entry;
    try {
      const url = new URL(this.urlOf(chunk.lod, chunk.cx, chunk.cy, chunk.cz), window.location.href);
      const response = await fetch(url, { signal: entry.controller.signal });
      if (response.status === 503) {
        const seconds = Number(response.headers.get('Retry-After'));
        await response.arrayBuffer();
        entry.state = 'waiting';
        entry.retryAt = performance.now() + (seconds > 0 ? seconds * 1000 : DEFAULT_RETRY_MS);
        this.counters.retried += 1;
        return;
      }
      if (!response.ok) {
        const problem = await response.json();
        throw new Error(`${response.status} ${problem.title}: ${problem.detail}`);
      }
      const cache = response.headers.get('X-Cache') || 'unknown';
      const buffer = await response.arrayBuffer();
      this.counters.received += 1;
      this.counters.bytesDecoded += buffer.byteLength;
      this.counters.xcache[cache] = (this.counters.xcache[cache] || 0) + 1;
      const gltf = await this.parse(buffer, url);
      if (!current()) { // it fell out of range after its body had arrived: too late to abort
        dispose(gltf.scene, this.material, this.blockMaterials);
        this.counters.discarded += 1;
        return;
      }
      this.show(entry, gltf);
    } catch (error) {
      if (error.name === 'AbortError') {
        this.counters.aborted += 1;
      } else if (current()) {
        entry.state = 'failed'; // not retried until it leaves the view and comes back
        this.counters.errors += 1;
        this.counters.lastError = String(error.message || error);
      }
    } finally {
      this.counters.inFlight -= 1;
    }
  }

  /** The glTF of ``buffer``, fetched from ``url`` (the base of its relative URIs). */
  async parse(buffer, url) {
    const meshopt = glbRequires(buffer, MESHOPT_EXTENSION);
    if (meshopt) this.counters.meshopt += 1;
    if (this.meshoptReady === null && meshopt) {
      // Only a GLB that needs it loads the decoder (and its WebAssembly).
      this.meshoptReady = import('three/addons/libs/meshopt_decoder.module.js').then(
        async ({ MeshoptDecoder }) => {
          await MeshoptDecoder.ready;
          this.loader.setMeshoptDecoder(MeshoptDecoder);
        },
      );
    }
    if (this.meshoptReady !== null) await this.meshoptReady;
    return this.loader.parseAsync(buffer, new URL('.', url).href);
  }

  /** Per shared block material: whether its texture's image has loaded, and its size. */
  textureReport() {
    const report = {};
    for (const [name, material] of this.blockMaterials) {
      const image = material.map?.image;
      report[name] = image ? { width: image.width, height: image.height } : null;
    }
    return report;
  }

  /** Per shared block material: whether it draws vertex colours (the AO) and flat normals. */
  shadingReport() {
    const report = {};
    for (const [name, material] of this.blockMaterials) {
      report[name] = { vertexColors: material.vertexColors, flatShading: material.flatShading };
    }
    return report;
  }

  /** Replace ``node``'s material by the shared one of its name (the first chunk's), and shade
   * its geometry's AO as vertex colours. */
  shareBlockMaterial(node) {
    shadeAmbientOcclusion(node.geometry);
    const own = node.material;
    const shared = this.blockMaterials.get(own.name);
    if (shared === undefined) {
      own.vertexColors = true; // never drawn yet: no program to rebuild
      this.blockMaterials.set(own.name, own);
      return;
    }
    if (shared === own) return;
    node.material = shared; // own (and its texture) was never drawn: nothing is on the GPU
    own.dispose();
  }

  show(entry, gltf) {
    const hasMaterials = (gltf.parser.json.materials || []).length > 0;
    let triangles = 0;
    const meshes = [];
    const parts = {};
    gltf.scene.traverse((node) => {
      const face = PART_FACES.get(node.userData.name);
      if (face !== undefined) {
        parts[face] = node;
        node.visible = false; // until the layout says its neighbour is finer
      }
      if (!node.isMesh) return;
      meshes.push(node);
      if (!hasMaterials) node.material = this.material;
      else if (this.blocks) this.shareBlockMaterial(node);
      const index = node.geometry.index;
      triangles += (index ? index.count : node.geometry.attributes.position.count) / 3;
    });
    entry.state = 'loaded';
    entry.triangles = triangles;
    entry.meshes = meshes;
    entry.parts = parts;
    this.counters.loaded += 1;
    this.counters.lodLoaded[entry.lod] = (this.counters.lodLoaded[entry.lod] || 0) + 1;
    if (meshes.length > 0) {
      const side = this.bounds.chunkSize * 2 ** entry.lod;
      // The body's extent: transition parts lie on the faces and would say nothing.
      const body = gltf.scene.getObjectByName('body') ?? gltf.scene;
      const bounds = new THREE.Box3().setFromObject(body);
      entry.touchesBottom = bounds.min.y - entry.cy * side < BOTTOM_TOUCH_BLOCKS * 2 ** entry.lod;
      entry.touchesTop = (entry.cy + 1) * side - bounds.max.y < BOTTOM_TOUCH_BLOCKS * 2 ** entry.lod;
      entry.object = gltf.scene;
      gltf.scene.matrixAutoUpdate = false; // chunks never move
      gltf.scene.updateMatrixWorld(true);
      this.applyFaces(entry);
      this.scene.add(gltf.scene);
      this.sceneVersion += 1;
      this.counters.withMesh += 1;
      this.counters.triangles += triangles;
      if (this.counters.firstMeshAt === null) this.counters.firstMeshAt = performance.now();
    }
  }
}

/** Whether two maps hold the same entries. */
function sameMap(a, b) {
  if (a.size !== b.size) return false;
  for (const [key, value] of a) if (b.get(key) !== value) return false;
  return true;
}

const aoColors = new WeakMap(); // a GLB's _AO attribute -> its colour attribute (parts share it)

/** Give ``geometry`` a ``color`` attribute, the grey ``AO_LEVELS`` of its ``_ao`` levels. */
function shadeAmbientOcclusion(geometry) {
  const ao = geometry.getAttribute('_ao');
  if (ao === undefined) return;
  let colors = aoColors.get(ao);
  if (colors === undefined) {
    const grey = new Float32Array(3 * ao.count);
    for (let i = 0; i < ao.count; i += 1) grey.fill(AO_LEVELS[ao.getX(i)], 3 * i, 3 * i + 3);
    colors = new THREE.BufferAttribute(grey, 3);
    aoColors.set(ao, colors);
  }
  geometry.setAttribute('color', colors);
  geometry.deleteAttribute('_ao');
}

/** Dispose the geometries (and own materials) under ``root``; ``shared`` and the shared block
 * materials stay (with their textures, until ``clear``). */
function dispose(root, shared, blockMaterials = new Map()) {
  root.traverse((node) => {
    if (!node.isMesh) return;
    node.geometry.dispose();
    if (node.material !== shared && blockMaterials.get(node.material.name) !== node.material) {
      node.material.dispose();
    }
  });
}
