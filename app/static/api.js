// What the pages know of the service: only its public, documented routes.
//
// The pages read /v1/info, /v1/presets and the OpenAPI contract (/openapi.json) once, and learn
// from the contract which optional features this service has: level-of-detail chunk routes and
// a meshopt option on GLB chunks and the column index appear there when they exist, so a page
// never probes a route that might answer 404.

const SEED_PATTERN = /^-?[0-9]{1,19}$/;
const INT64_MIN = -(2n ** 63n);
const INT64_MAX = 2n ** 63n - 1n;
export const CHUNK_ROUTE = '/v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}';
const LOD_CHUNKS = /^\/v1\/worlds\/\{seed\}\/lod\/\{[a-z]+\}\/chunks\//;
const COLUMN_ROUTE = /^\/v1\/worlds\/\{seed\}\/lod\/\{[a-z]+\}\/columns\/\{cx\}\/\{cz\}\.json$/;
const REGION_ROUTE = /^\/v1\/worlds\/\{seed\}\/lod\/\{[a-z]+\}\/columns\/regions\/\{rx\}\/\{rz\}\.json$/;
const COLUMN_BATCH_ROUTE = '/v1/worlds/{seed}/columns';

/** A seed as the canonical decimal string, or null when it is not a signed 64-bit integer. */
export function parseSeed(text) {
  const trimmed = String(text).trim();
  if (!SEED_PATTERN.test(trimmed)) return null;
  const value = BigInt(trimmed);
  return value >= INT64_MIN && value <= INT64_MAX ? value.toString() : null;
}

/** The JSON body of ``url``; a problem document becomes an Error naming its detail. */
export async function getJson(url) {
  const response = await fetch(url);
  const body = await response.json();
  if (!response.ok) throw new Error(`${response.status} ${body.title}: ${body.detail}`);
  return body;
}

/** Enum values a query parameter accepts (plain, or in an anyOf as FastAPI writes optionals). */
function enumOf(schema) {
  if (!schema) return [];
  if (schema.enum) return schema.enum;
  return (schema.anyOf || []).flatMap(enumOf);
}

/** The service's info, presets and optional features (from its OpenAPI contract). */
export async function discover() {
  const [info, presets, contract] = await Promise.all([
    getJson('/v1/info'), getJson('/v1/presets'), getJson('/openapi.json'),
  ]);
  const paths = Object.keys(contract.paths);
  const chunkGet = contract.paths[CHUNK_ROUTE]?.get || {};
  const parameters = (chunkGet.parameters || []).filter((p) => p.in === 'query');
  const meshopt = parameters.find((p) => enumOf(p.schema).includes('meshopt'));
  return {
    info,
    presets,
    quantize: parameters.some((p) => p.name === 'quantize'),
    meshoptParameter: meshopt ? meshopt.name : null,
    lod: paths.some((p) => LOD_CHUNKS.test(p)),
    columns: paths.some((p) => COLUMN_ROUTE.test(p)),
    columnRegions: paths.some((p) => REGION_ROUTE.test(p)),
    columnBatch: Boolean(contract.paths[COLUMN_BATCH_ROUTE]?.post),
    tiles: paths.some((p) => p.includes('/tiles/{z}/{x}/{y}.png')),
  };
}

/** The GLB URL of chunk (cx, cy, cz) of level ``lod`` (today's URL at level 0): quantized,
 * meshopt-compressed where the service has it. */
export function chunkUrl(features, world, lod, cx, cy, cz) {
  const query = new URLSearchParams();
  if (world.preset !== 'default') query.set('preset', world.preset);
  if (features.meshoptParameter) {
    query.set(features.meshoptParameter, 'meshopt'); // quantized as well (implied)
  } else if (features.quantize) {
    query.set('quantize', 'true');
  }
  const tail = query.size ? `?${query}` : '';
  const level = lod === 0 ? '' : `lod/${lod}/`;
  return `/v1/worlds/${world.seed}/${level}chunks/${cx}/${cy}/${cz}.glb${tail}`;
}

/** The page's hash (``#seed=42&x=…``) as an object of strings. */
export function readHash() {
  return Object.fromEntries(new URLSearchParams(window.location.hash.slice(1)));
}

/** Replace the hash without a history entry per camera move. */
export function writeHash(values) {
  const hash = `#${new URLSearchParams(values)}`;
  if (hash !== window.location.hash) window.history.replaceState(null, '', hash);
}
