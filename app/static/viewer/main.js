// The 3D viewer page: a world's chunks streamed around a flying camera, with an overlay of what
// the streaming costs. Deep link: #seed=42&preset=default&x=0&y=80&z=0&yaw=0&pitch=-20&d=256,
// and &mesh=blocks for the block meshes (textured cubes, ``?mesh=blocks``) instead of the smooth
// surface.
//
// For tests and tools the page exposes ``window.worldgenViewer``: ``ready`` (a promise), ``state()``
// (counters, bytes, camera, frame time, block textures in use), ``setPose(pose)``,
// ``streamNow()``, ``loadedKeys()``,
// ``transitions()`` (the faces shown per loaded LOD chunk) and ``layout(x, z, radius)`` (the
// ring layout of horizon.js, for comparison with the Python rule).

import * as THREE from 'three';
import { chunkUrl, describe, discover, parseSeed, readHash, writeHash } from '../api.js';
import { FlyControls } from './controls.js';
import { ColumnIndex } from './column_index.js';
import { columns, finerFaces, squares } from './horizon.js';
import { ChunkStreamer } from './streamer.js';

const SKY = 0x9cc3e6;
const DEFAULT_POSE = { x: 0, y: 80, z: 0, yaw: 0, pitch: -20 };
const DEFAULT_DISTANCE = 256; // blocks: a complete view in seconds on a cold two-core server
const LOD0_MAX_DISTANCE = 1024;
// Without LOD routes a view is LOD-0 chunks only: farther than this is thousands of columns.
const BAND_BELOW = 160;
const BAND_ABOVE = 96;
// Without the column index a client cannot know where a column's surface is: it walks a
// vertical band around the camera, from 160 blocks below (sea floors, valleys seen from a
// hill) to 96 above (peaks), rather than the preset's whole height (640 blocks for default).
// With the index only the columns next to the camera's load the band (the camera may be in a
// cave); the others load the chunks the index lists.
const FOG_START = 0.6; // of the view distance: fog begins there and is opaque at the distance
const HASH_INTERVAL_MS = 500; // the hash follows the camera at most twice a second
const OVERLAY_INTERVAL_MS = 250;
const RATE_WINDOW_MS = 2000; // requests per second over the last two seconds
const FRAME_SMOOTHING = 0.1; // exponential average of frame times
const LOADING_FRAME_MS = 100; // chunks that arrive while the camera is still: ten draws a second
const DRAW_BUDGET_FACTOR = 10;
// ... or fewer: while the camera is still, drawing takes at most a tenth of the time, so a slow
// (software) renderer does not starve the loading; a moving camera is drawn every frame.
const MINIMAP_ZOOM_BELOW_MAX = 2; // the minimap tile: 4 blocks per pixel, 1,024 blocks across
const MINIMAP_INTERVAL_MS = 1000;
const TILE_PIXELS = 256; // tiles are 256 px squares, block (x, z) at tile (floor(x / (256 * 2^(max - z))), ...)

const NO_COUNTERS = { requested: 0, loaded: 0, withMesh: 0, inFlight: 0, complete: false };
const $ = (id) => document.getElementById(id);

function numberOr(text, fallback) {
  const value = Number(text);
  return text !== undefined && text !== '' && Number.isFinite(value) ? value : fallback;
}

/** Vertex colours are sRGB bytes; three.js lights in linear space: decode them in the shader. */
function terrainMaterial() {
  const material = new THREE.MeshLambertMaterial({ vertexColors: true });
  material.onBeforeCompile = (shader) => {
    shader.vertexShader = shader.vertexShader.replace(
      '#include <color_vertex>',
      '#include <color_vertex>\n\tvColor.rgb = pow( vColor.rgb, vec3( 2.2 ) );',
    );
  };
  return material;
}

class WireMeter {
  // Bytes on the wire and browser-cache hits of the API's responses, from Resource Timing.
  constructor() {
    this.bytes = 0;
    this.browserCache = 0;
    this.responses = 0;
    this.times = [];
    new PerformanceObserver((list) => {
      for (const entry of list.getEntries()) {
        if (!new URL(entry.name).pathname.startsWith('/v1/')) continue;
        this.bytes += entry.transferSize;
        this.responses += 1;
        this.times.push(entry.responseEnd);
        if (entry.transferSize === 0 && entry.decodedBodySize > 0) this.browserCache += 1;
      }
      performance.clearResourceTimings(); // the observer has them; keep the buffer from filling
    }).observe({ type: 'resource', buffered: true });
  }

  rate(now) {
    while (this.times.length && this.times[0] < now - RATE_WINDOW_MS) this.times.shift();
    return (this.times.length * 1000) / RATE_WINDOW_MS;
  }
}

async function start() {
  const features = await discover();
  const info = features.info;
  const presetSelect = $('preset');
  for (const preset of features.presets) {
    presetSelect.append(new Option(`${preset.name}`, preset.name));
  }

  const renderer = new THREE.WebGLRenderer({ antialias: false, preserveDrawingBuffer: true });
  renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
  renderer.setSize(window.innerWidth, window.innerHeight);
  $('scene').append(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(SKY);
  scene.fog = new THREE.Fog(SKY, 1, 2);
  scene.add(new THREE.HemisphereLight(0xdfe9f5, 0x4a4036, 1.2));
  const sun = new THREE.DirectionalLight(0xffffff, 2.0);
  sun.position.set(-1, 1.4, -1); // from the north-west, as the map's hillshade
  scene.add(sun);
  const camera = new THREE.PerspectiveCamera(70, window.innerWidth / window.innerHeight, 0.5, 4000);
  const controls = new FlyControls(camera, renderer.domElement);
  const material = terrainMaterial();
  const wire = new WireMeter();

  let world = null;
  let streamer = null;
  let frames = 0;
  let firstTerrainFrameAt = null;
  let frameMs = 0;

  let index = null;
  let settingWorld = Promise.resolve();
  function setWorld(seed, preset, wantedDistance, mesh) {
    // One world at a time: a later choice waits for the descriptor of the one before.
    settingWorld = settingWorld.then(() => loadWorld(seed, preset, wantedDistance, mesh)).catch((error) => {
      $('message').textContent = String(error.message ?? error);
    });
    return settingWorld;
  }
  async function loadWorld(seed, preset, wantedDistance, wantedMesh) {
    const described = await describe(features, seed, preset);
    const distance = features.lod ? wantedDistance : Math.min(wantedDistance, LOD0_MAX_DISTANCE);
    const mesh = features.blocks && wantedMesh === 'blocks' ? 'blocks' : 'smooth';
    world = { seed, preset, distance, mesh, pinned: described.world, templates: described.templates };
    if (streamer !== null) streamer.clear();
    let mode = null;
    if (features.columnBatch) mode = 'batch';
    else if (features.columnRegions) mode = 'regions';
    else if (features.columns) mode = 'columns';
    index = mode === null ? null : new ColumnIndex(described.templates, mode);
    streamer = new ChunkStreamer({
      scene,
      material,
      urlOf: (lod, cx, cy, cz) => chunkUrl(features, world, lod, cx, cy, cz),
      bounds: { chunkSize: described.chunk_size, minY: described.min_y, maxY: described.max_y },
      viewDistance: distance,
      bandBelow: BAND_BELOW,
      bandAbove: BAND_ABOVE,
      lod: features.lod,
      index,
      blocks: mesh === 'blocks',
    });
    scene.fog.near = distance * FOG_START;
    scene.fog.far = distance;
    camera.far = distance * 1.5;
    camera.updateProjectionMatrix();
    $('seed').value = seed;
    presetSelect.value = preset;
    $('distance').value = String(distance);
    $('mesh').value = mesh;
    $('message').textContent = '';
  }

  function fromHash() {
    const hash = readHash();
    const seed = parseSeed(hash.seed ?? '42');
    const preset = features.presets.some((p) => p.name === hash.preset) ? hash.preset : 'default';
    if (seed === null) {
      $('message').textContent = `seed must be a 64-bit integer, got ${hash.seed}`;
      return;
    }
    const distance = numberOr(hash.d, DEFAULT_DISTANCE);
    const mesh = hash.mesh === 'blocks' ? 'blocks' : 'smooth';
    if (world === null || seed !== world.seed || preset !== world.preset ||
        distance !== world.distance || mesh !== world.mesh) {
      setWorld(seed, preset, distance, mesh);
    }
    controls.setPose({
      x: numberOr(hash.x, DEFAULT_POSE.x), y: numberOr(hash.y, DEFAULT_POSE.y),
      z: numberOr(hash.z, DEFAULT_POSE.z), yaw: numberOr(hash.yaw, DEFAULT_POSE.yaw),
      pitch: numberOr(hash.pitch, DEFAULT_POSE.pitch),
    });
  }

  function toHash() {
    if (world === null) return;
    const pose = controls.pose();
    writeHash({
      seed: world.seed, preset: world.preset,
      x: pose.x.toFixed(1), y: pose.y.toFixed(1), z: pose.z.toFixed(1),
      yaw: pose.yaw.toFixed(1), pitch: pose.pitch.toFixed(1), d: world.distance,
      ...(world.mesh === 'blocks' ? { mesh: 'blocks' } : {}),
    });
    $('map-link').href = `/map#seed=${world.seed}&preset=${world.preset}` +
      `&x=${Math.round(pose.x)}&z=${Math.round(pose.z)}`;
  }

  $('world').addEventListener('submit', (event) => {
    event.preventDefault();
    const seed = parseSeed($('seed').value);
    if (seed === null) {
      $('message').textContent = 'seed must be an integer in [-2^63, 2^63 - 1]';
      return;
    }
    setWorld(seed, presetSelect.value, Number($('distance').value), $('mesh').value);
    toHash();
  });
  window.addEventListener('hashchange', fromHash);
  let resized = true;
  window.addEventListener('resize', () => {
    resized = true;
    renderer.setSize(window.innerWidth, window.innerHeight);
    camera.aspect = window.innerWidth / window.innerHeight;
    camera.updateProjectionMatrix();
  });
  fromHash(); // a link with a bad seed shows why and loads nothing until a good one is given

  const minimap = $('minimap');
  let minimapTile = '';
  function updateMinimap() {
    // The tile of the map under the camera, from the tiles API when the service has it.
    if (!features.tileJson || features.tileJson.seed !== world.seed) return;
    const tiles = features.tileJson.json;
    const z = tiles.maxzoom - MINIMAP_ZOOM_BELOW_MAX;
    const blocks = TILE_PIXELS * 2 ** MINIMAP_ZOOM_BELOW_MAX;
    const p = camera.position;
    const url = tiles.tiles[0].replace('{z}', z).replace('{x}', Math.floor(p.x / blocks))
      .replace('{y}', Math.floor(p.z / blocks));
    if (url !== minimapTile) {
      minimapTile = url;
      minimap.src = url;
      minimap.hidden = false;
    }
  }
  async function loadTileJson() {
    if (!features.tiles) return;
    const seed = world.seed;
    const response = await fetch(world.templates.tilejson);
    if (response.ok) features.tileJson = { seed, json: await response.json() };
  }

  function overlay(now) {
    const c = streamer.counters;
    const mix = Object.entries(c.xcache).map(([k, v]) => `${k} ${v}`).join(' · ') || '-';
    const pose = controls.pose();
    $('overlay').textContent = [
      `seed ${world.seed} · ${world.pinned} · view ${world.distance} blocks`,
      `GLB ${world.mesh === 'blocks' ? `blocks (${streamer.blockMaterials.size} textured ` +
        'materials), ' : ''}${features.meshopt ? 'meshopt' : features.quantize ? 'quantized' : 'plain'}` +
        ` · LOD ${streamer.rings ? `rings (${lodMix(c.lodLoaded)}), ` +
          `${c.transitionsShown} transitions shown` : '0 only'}` +
        ` · column index ${index === null ? 'none' : `${index.requests} requests`}`,
      `chunks ${c.loaded} loaded (${c.withMesh} with mesh) · ${c.inFlight} in flight · ` +
        `${c.missing} to load${c.complete ? ' · complete' : ''}`,
      `${(wire.bytes / 1e6).toFixed(2)} MB received (${(c.bytesDecoded / 1e6).toFixed(2)} MB decoded)` +
        ` · ${wire.rate(now).toFixed(1)} req/s`,
      `X-Cache ${mix} · browser cache ${wire.browserCache}`,
      `frame ${frameMs.toFixed(1)} ms · draw ${drawMs.toFixed(1)} ms · ` +
        `${(c.triangles / 1000).toFixed(0)}k triangles · ` +
        `${renderer.info.memory.geometries} geometries`,
      `x ${pose.x.toFixed(0)} y ${pose.y.toFixed(0)} z ${pose.z.toFixed(0)} · ` +
        `yaw ${pose.yaw.toFixed(0)} pitch ${pose.pitch.toFixed(0)}` +
        (c.lastError ? `\nlast error: ${c.lastError}` : ''),
    ].join('\n');
  }

  function lodMix(loaded) {
    return Object.entries(loaded).filter(([, v]) => v > 0).map(([k, v]) => `${k}: ${v}`)
      .join(' ') || '-';
  }

  let last = performance.now();
  let lastDraw = 0;
  let drawnVersion = -1;
  let drawMs = 0;
  let drawCost = 0; // ms from the last draw to the next frame (null until that frame)
  let lastHash = 0;
  let lastOverlay = 0;
  let lastMinimap = 0;
  let tileWorld = null;
  function frame(now) {
    const seconds = Math.min((now - last) / 1000, 0.1);
    frameMs = frameMs === 0 ? now - last : frameMs + FRAME_SMOOTHING * (now - last - frameMs);
    last = now;
    controls.update(seconds);
    streamer?.update(camera, now);
    // Draw when the camera moved, and as chunks arrive at most every LOADING_FRAME_MS (or ten
    // times the last draw's cost): a still view costs nothing.
    const version = streamer?.sceneVersion ?? 0;
    if (drawCost === null) drawCost = now - lastDraw; // the frame after a draw shows its cost
    const loadingInterval = Math.max(LOADING_FRAME_MS, DRAW_BUDGET_FACTOR * drawCost);
    if (controls.changed || resized || (version !== drawnVersion && now - lastDraw >= loadingInterval)) {
      const started = performance.now();
      renderer.render(scene, camera);
      drawMs = drawMs === 0 ? performance.now() - started
        : drawMs + FRAME_SMOOTHING * (performance.now() - started - drawMs);
      controls.changed = false;
      resized = false;
      drawnVersion = version;
      lastDraw = now;
      drawCost = null;
      frames += 1;
      if (firstTerrainFrameAt === null && streamer?.counters.withMesh > 0) {
        firstTerrainFrameAt = now;
      }
    }
    if (controls.moved && now - lastHash > HASH_INTERVAL_MS) {
      controls.moved = false;
      lastHash = now;
      toHash();
    }
    if (streamer !== null && now - lastOverlay > OVERLAY_INTERVAL_MS) {
      lastOverlay = now;
      overlay(now);
    }
    if (world !== null && tileWorld !== world) {
      tileWorld = world;
      loadTileJson();
    }
    if (world !== null && now - lastMinimap > MINIMAP_INTERVAL_MS) {
      lastMinimap = now;
      updateMinimap();
    }
    requestAnimationFrame(frame);
  }
  requestAnimationFrame(frame);
  toHash();

  /** The distinct geometries the scene holds (a chunk's terrain, water and tree kinds). */
  function sceneGeometries() {
    const seen = new Set();
    scene.traverse((node) => {
      if (node.geometry !== undefined) seen.add(node.geometry);
    });
    return seen.size;
  }

  return {
    state() {
      return {
        counters: structuredClone(streamer?.counters ?? NO_COUNTERS),
        wireBytes: wire.bytes,
        browserCache: wire.browserCache,
        apiResponses: wire.responses,
        geometries: renderer.info.memory.geometries,
        sceneGeometries: sceneGeometries(),
        pose: controls.pose(),
        world: world === null ? null : { seed: world.seed, preset: world.preset,
          pinned: world.pinned, distance: world.distance, mesh: world.mesh },
        blockTextures: streamer?.textureReport() ?? {},
        blockShading: streamer?.shadingReport() ?? {},
        features: {
          quantize: features.quantize, meshopt: features.meshopt, lod: features.lod,
          columns: features.columns, columnRegions: features.columnRegions,
          columnBatch: features.columnBatch, blocks: features.blocks,
        },
        indexMode: index?.mode ?? null,
        rings: streamer?.rings ?? false,
        indexRequests: index?.requests ?? 0,
        indexFailures: index?.failures ?? 0,
        frames,
        frameMs,
        drawMs,
        firstTerrainFrameAt,
      };
    },
    setPose(pose) {
      controls.setPose({ ...controls.pose(), ...pose });
    },
    /** Run the streamer now (not at its next interval): wanted set, cancellations, unloads. */
    streamNow() {
      if (streamer === null) return;
      streamer.lastUpdate = -Infinity;
      streamer.update(camera, performance.now());
    },
    /** Keys of the chunks loaded now: ``cx,cy,cz`` at level 0, ``lod/cx,cy,cz`` above. */
    loadedKeys() {
      return [...(streamer?.entries.values() ?? [])].filter((e) => e.state === 'loaded').map((e) => e.key);
    },
    /** Per loaded LOD chunk with a mesh: its key, the faces whose transition node is visible,
     * and per face the morph weights of its meshes. */
    transitions() {
      const out = [];
      for (const e of streamer?.entries.values() ?? []) {
        if (e.state !== 'loaded' || e.object === null || e.lod === 0) continue;
        const shown = Object.entries(e.parts).filter(([, node]) => node.visible).map(([f]) => f);
        const weights = {};
        for (const mesh of e.meshes) {
          for (const [face, i] of Object.entries(mesh.morphTargetDictionary ?? {})) {
            (weights[face] ??= []).push(mesh.morphTargetInfluences[i]);
          }
        }
        out.push({ key: e.key, faces: e.faces ?? '', shown, parts: Object.keys(e.parts), weights });
      }
      return out;
    },
    layout(x, z, radius) {
      const rings = squares(x, z, radius, info.chunk_size);
      return columns(x, z, radius, info.chunk_size, rings).map((c) => [
        ...c, finerFaces(rings, c, info.chunk_size),
      ]);
    },
  };
}

window.worldgenViewer = { ready: start().then((api) => Object.assign(window.worldgenViewer, api)) };
