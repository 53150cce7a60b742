"""Render a surfopt terrain tileset with CesiumJS in headless Chromium: ``python render.py OUT.png``.

Builds the tileset of matplotlib's Jacksboro DEM (as a UTM GeoTIFF, the test's), serves it and
CesiumJS (tests/cesium/node_modules/cesium) on 127.0.0.1, and has Debian's ``chromium`` take a
screenshot. No imagery: the globe is a solid colour lit by the sun, so nothing is fetched from
the network.
"""

from __future__ import annotations

import functools
import http.server
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent
PAGE = """<!doctype html><html><head><meta charset="utf-8">
<script src="cesium/Cesium.js"></script>
<link href="cesium/Widgets/widgets.css" rel="stylesheet">
<style>html,body,#c{margin:0;width:100%;height:100%;overflow:hidden}</style></head>
<body><div id="c"></div><script>
(async () => {
  const terrain = await Cesium.CesiumTerrainProvider.fromUrl("tiles/", {requestVertexNormals: true});
  const viewer = new Cesium.Viewer("c", {baseLayer: false, terrainProvider: terrain,
    animation: false, timeline: false, baseLayerPicker: false, geocoder: false,
    homeButton: false, sceneModePicker: false, navigationHelpButton: false,
    fullscreenButton: false, infoBox: false, selectionIndicator: false,
    skyBox: false, skyAtmosphere: false});
  const g = viewer.scene.globe;
  g.baseColor = Cesium.Color.fromCssColorString("#c9b48a");
  g.enableLighting = true;
  g.showGroundAtmosphere = false;
  // a low light from the west-north-west, in the DEM's local frame: the relief casts shade
  const enu = Cesium.Transforms.eastNorthUpToFixedFrame(Cesium.Cartesian3.fromDegrees(-84.25, 36.6));
  const dir = Cesium.Matrix4.multiplyByPointAsVector(enu, new Cesium.Cartesian3(0.8, -0.3, -0.5),
    new Cesium.Cartesian3());
  viewer.scene.light = new Cesium.DirectionalLight({direction: Cesium.Cartesian3.normalize(dir, dir),
    intensity: 2.5});
  g.maximumScreenSpaceError = 1.5;
  viewer.scene.verticalExaggeration = 3.0;
  viewer.clock.currentTime = Cesium.JulianDate.fromIso8601("2024-06-21T15:00:00Z");
  viewer.camera.setView({destination: Cesium.Cartesian3.fromDegrees(-84.24, 36.36, 9000),
    orientation: {heading: 0.0, pitch: Cesium.Math.toRadians(-28), roll: 0}});
})();
</script></body></html>"""


def main(out_png: str) -> None:
    sys.path.insert(0, str(HERE.parent))
    from surfopt.terrain import build_tileset
    from test_terrain import write_jacksboro_utm

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_jacksboro_utm(root / "dem.tif")
        build_tileset(root / "dem.tif", root / "site" / "tiles", time_limit=0.5)
        (root / "site" / "cesium").symlink_to(HERE / "node_modules" / "cesium" / "Build" / "Cesium")
        (root / "site" / "index.html").write_text(PAGE)
        handler = functools.partial(
            http.server.SimpleHTTPRequestHandler, directory=str(root / "site")
        )
        handler.log_message = lambda *a: None
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        url = f"http://127.0.0.1:{server.server_address[1]}/index.html"
        profile = root / "profile"
        profile.mkdir()
        cmd = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
               "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", f"--user-data-dir={profile}", "--enable-unsafe-swiftshader",
               "--window-size=1200,700", "--virtual-time-budget=60000",
               f"--screenshot={Path(out_png).resolve()}", url]  # fmt: skip
        try:
            subprocess.run(cmd, check=True, timeout=300, capture_output=True)
        finally:
            server.shutdown()
    print(out_png)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "terrain.png")
