// The front door: what the service says of itself in /v1/info (its version and its generator's)
// shown under the links, which work without it.

import { getJson } from '../api.js';

const $ = (id) => document.getElementById(id);

const info = await getJson('/v1/info');
$('service-version').textContent = info.version;
$('generator-version').textContent = info.generator_version;
$('about').hidden = false;
