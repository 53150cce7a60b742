// Loads a surfopt tileset with CesiumJS's own CesiumTerrainProvider and samples its heights.
// usage: node sample.mjs URL POINTS.json LEVEL  ->  {"most_detailed": [...], "level": [...]}
// POINTS.json: [[lon, lat], ...] in degrees.
import { readFileSync } from "node:fs";
import {
  Cartographic,
  CesiumTerrainProvider,
  sampleTerrain,
  sampleTerrainMostDetailed,
} from "@cesium/engine";

const [url, pointsFile, level] = process.argv.slice(2);
const points = JSON.parse(readFileSync(pointsFile, "utf8"));
const make = () => points.map(([lon, lat]) => Cartographic.fromDegrees(lon, lat));
const provider = await CesiumTerrainProvider.fromUrl(url, { requestVertexNormals: true });
const detailed = await sampleTerrainMostDetailed(provider, make());
const atLevel = await sampleTerrain(provider, Number(level), make());
const heights = (cs) => cs.map((c) => (Number.isFinite(c.height) ? c.height : null));
process.stdout.write(
  JSON.stringify({
    most_detailed: heights(detailed),
    level: heights(atLevel),
    has_vertex_normals: provider.hasVertexNormals,
    max_error: [0, 1, 2].map((l) => provider.getLevelMaximumGeometricError(l)),
    available_root: provider.getTileDataAvailable(0, 0, 0),
  }),
);
process.exit(0);
