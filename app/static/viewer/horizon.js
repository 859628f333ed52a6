// The ring layout of level-of-detail chunks around a camera, the same rule as the Python
// module worldgen/tools/horizon.py (whose docstring states it; tests/test_viewer.py compares
// the two): level 0 reaches 128 blocks, each further level twice as far, the last one the view
// distance; level k's square is widened to the next coarser level's chunk grid and holds level
// k-1's square with one level-k chunk to spare on every side; level k draws its square minus
// level k-1's. A chunk's face whose neighbour is one level finer shows its transition part.

export const RING0_BLOCKS = 128;
export const MAX_LOD = 6;
export const SIDE_FACES = ['-x', '+x', '-z', '+z'];

/** The reach of each level in blocks, level 0 first; the last is ``radius``. */
export function reaches(radius) {
  if (!(radius > 0) || radius > RING0_BLOCKS * 2 ** MAX_LOD) {
    throw new RangeError(`radius=${radius} must be in [1, ${RING0_BLOCKS * 2 ** MAX_LOD}]`);
  }
  const out = [];
  for (let k = 0; ; k++) {
    const reach = RING0_BLOCKS * 2 ** k;
    if (reach >= radius) {
      out.push(radius);
      return out;
    }
    out.push(reach);
  }
}

const floorTo = (value, step) => Math.floor(value / step) * step;
const ceilTo = (value, step) => Math.ceil(value / step) * step;

/** Every level's square {lod, x0, z0, x1, z1} (blocks, max exclusive) around block (x, z). */
export function squares(x, z, radius, chunkSize) {
  const levels = reaches(radius);
  const out = [];
  levels.forEach((reach, k) => {
    const grid = chunkSize * 2 ** (k + 1 < levels.length ? k + 1 : k);
    let x0 = floorTo(x - reach, grid);
    let z0 = floorTo(z - reach, grid);
    let x1 = ceilTo(x + reach, grid);
    let z1 = ceilTo(z + reach, grid);
    if (out.length) {
      const inner = out[out.length - 1];
      const spare = chunkSize * 2 ** k;
      x0 = Math.min(x0, floorTo(inner.x0 - spare, grid));
      z0 = Math.min(z0, floorTo(inner.z0 - spare, grid));
      x1 = Math.max(x1, ceilTo(inner.x1 + spare, grid));
      z1 = Math.max(z1, ceilTo(inner.z1 + spare, grid));
    }
    out.push({ lod: k, x0, z0, x1, z1 });
  });
  return out;
}

const holds = (square, x, z) => square.x0 <= x && x < square.x1 && square.z0 <= z && z < square.z1;

/** The columns [lod, cx, cz] to show: level by level from 0, each level's nearest first. */
export function columns(x, z, radius, chunkSize, rings = squares(x, z, radius, chunkSize)) {
  const out = [];
  for (const square of rings) {
    const side = chunkSize * 2 ** square.lod;
    const inner = square.lod ? rings[square.lod - 1] : null;
    const level = [];
    for (let cz = square.z0 / side; cz < square.z1 / side; cz++) {
      for (let cx = square.x0 / side; cx < square.x1 / side; cx++) {
        if (inner !== null && holds(inner, cx * side, cz * side)) continue;
        level.push([Math.hypot((cx + 0.5) * side - x, (cz + 0.5) * side - z), cx, cz]);
      }
    }
    level.sort((a, b) => a[0] - b[0] || a[1] - b[1] || a[2] - b[2]);
    for (const [, cx, cz] of level) out.push([square.lod, cx, cz]);
  }
  return out;
}

/** The level drawn at block (x, z), or null outside every square. */
export function levelAt(rings, x, z) {
  for (const square of rings) if (holds(square, x, z)) return square.lod;
  return null;
}

/** The side faces of column [lod, cx, cz] whose neighbour is one level finer. */
export function finerFaces(rings, [lod, cx, cz], chunkSize) {
  if (lod === 0) return [];
  const side = chunkSize * 2 ** lod;
  const x0 = cx * side;
  const z0 = cz * side;
  const outside = {
    '-x': [x0 - 1, z0], '+x': [x0 + side, z0], '-z': [x0, z0 - 1], '+z': [x0, z0 + side],
  };
  return SIDE_FACES.filter((face) => levelAt(rings, ...outside[face]) === lod - 1);
}
