// What the pages know of the service: only its public, documented entry points.
//
// The pages read /v1/info (the generator and the URL templates of every resource) and
// /v1/presets once, then a world's descriptor (GET /v1/worlds/{seed}?preset=...: the world
// the preset names for now, pinned, and the templates of its resources) each time the world
// changes. Every URL a page asks for is one of those templates filled in, never built by hand:
// the URLs name their generator and pinned world, so a cached chunk never belongs to another.
// What the service has (level-of-detail chunks, the column index, tiles, meshopt) is what its
// templates list.

const SEED_PATTERN = /^-?[0-9]{1,19}$/;
const INT64_MIN = -(2n ** 63n);
const INT64_MAX = 2n ** 63n - 1n;
const VARIABLE = /\{([?+]?)([a-z_,]+)\}/g;

/** A seed as the canonical decimal string, or null when it is not a signed 64-bit integer. */
export function parseSeed(text) {
  const trimmed = String(text).trim();
  if (!SEED_PATTERN.test(trimmed)) return null;
  const value = BigInt(trimmed);
  return value >= INT64_MIN && value <= INT64_MAX ? value.toString() : null;
}

/** An RFC 6570 template filled in, for the expressions the service's templates use:
 * ``{name}`` (simple), ``{+name}`` (reserved: keeps the ``@`` of a pinned preset) and ``{?a,b}``
 * (form-style query; a variable without a value left out). The result is the canonical URL. */
export function expand(template, values) {
  return template.replace(VARIABLE, (_, operator, names) => {
    if (operator === '') return encodeURIComponent(String(values[names]));
    if (operator === '+') return encodeURI(String(values[names]));
    const pairs = names.split(',').filter((name) => values[name] !== undefined && values[name] !== null)
      .map((name) => `${name}=${encodeURIComponent(String(values[name]))}`);
    return pairs.length ? `?${pairs.join('&')}` : '';
  });
}

/** The JSON body of ``url``; a problem document becomes an Error naming its detail. */
export async function getJson(url) {
  const response = await fetch(url);
  const body = await response.json();
  if (!response.ok) throw new Error(`${response.status} ${body.title}: ${body.detail}`);
  return body;
}

/** The service's info, presets and what its templates offer. */
export async function discover() {
  const [info, presets] = await Promise.all([getJson('/v1/info'), getJson('/v1/presets')]);
  const templates = info.templates;
  return {
    info,
    presets,
    meshopt: templates.chunk.includes('compression'),
    quantize: templates.chunk.includes('quantize'),
    lod: 'lod_chunk' in templates,
    columns: 'column' in templates,
    columnRegions: 'column_region' in templates,
    columnBatch: 'columns' in templates,
    tiles: 'tile' in templates,
    blocks: templates.chunk.includes('mesh'),
  };
}

/** A world's descriptor: ``world`` (the pinned preset or world id its URLs name), its bounds and
 * the templates of its resources. */
export function describe(features, seed, preset) {
  return getJson(expand(features.info.templates.descriptor, { seed, preset }));
}

/** The GLB URL of chunk (cx, cy, cz) of level ``lod`` of the described world: meshopt-compressed
 * (quantized as well) where the service has it, else quantized; the block mesh when
 * ``world.mesh`` is ``blocks`` (its textures referenced relative to the URL); at level >= 1
 * with the transition parts of ``faces`` only (a list of face names, or undefined for all six;
 * smooth meshes only). */
export function chunkUrl(features, world, lod, cx, cy, cz, faces) {
  const values = { cx, cy, cz, lod, format: 'glb' };
  if (features.meshopt) values.compression = 'meshopt';
  else if (features.quantize) values.quantize = 'true';
  if (world.mesh === 'blocks') values.mesh = 'blocks';
  else if (lod > 0 && faces !== undefined) values.faces = faces.length ? faces.join(',') : 'none';
  return expand(lod === 0 ? world.templates.chunk : world.templates.lod_chunk, values);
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
