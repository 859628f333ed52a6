// The column index of the service (GET /v1/worlds/{seed}/lod/{lod}/columns/...): which cy of a
// chunk column the top surface may cross (``surface``: conservative, may list an empty chunk,
// never leaves one out). Read a region of 16 x 16 columns at a time when the service has the
// region form, else column by column; kept for the world's lifetime (a few numbers a column).

export const REGION_COLUMNS = 16;

export class ColumnIndex {
  /** base: ``/v1/worlds/{seed}/lod``; query: '' or '?preset=…'; regions: the region form. */
  constructor(base, query, regions) {
    this.base = base;
    this.query = query;
    this.regions = regions;
    this.known = new Map(); // region or column key -> 'pending' | 'failed' | document
    this.requests = 0;
    this.failures = 0;
  }

  /** Column (lod, cx, cz)'s surface range {min, max} (empty when min > max); undefined while
   * it is being fetched (the fetch starts here); false when the index could not be read (the
   * caller walks the column instead). */
  range(lod, cx, cz) {
    const rx = Math.floor(cx / REGION_COLUMNS);
    const rz = Math.floor(cz / REGION_COLUMNS);
    const key = this.regions ? `${lod}/r${rx},${rz}` : `${lod}/${cx},${cz}`;
    const known = this.known.get(key);
    if (known === undefined) {
      const path = this.regions ? `columns/regions/${rx}/${rz}` : `columns/${cx}/${cz}`;
      this.fetch(key, `${this.base}/${lod}/${path}.json${this.query}`);
      return undefined;
    }
    if (known === 'pending') return undefined;
    if (known === 'failed') return false;
    if (!this.regions) return { min: known.surface.cy_min, max: known.surface.cy_max };
    const i = cx - known.cx_min;
    const j = cz - known.cz_min;
    return { min: known.surface_min[j][i], max: known.surface_max[j][i] };
  }

  async fetch(key, url) {
    this.known.set(key, 'pending');
    this.requests += 1;
    try {
      const response = await fetch(url);
      if (!response.ok) throw new Error(`${response.status}`);
      this.known.set(key, await response.json());
    } catch {
      this.failures += 1;
      this.known.set(key, 'failed');
    }
  }
}
