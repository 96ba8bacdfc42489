"""swarmtwin stage 4 (Python side): depth maps rendered from a site's splats -> collision mesh.

`swarmtwin mesh SITE` renders median depth + alpha + colour from the training views and from virtual views over the
site into `SITE/mesh/views/` with `SITE/mesh/views.json`, then runs `python -m site_mesh build SITE`, which

1. fuses the depth maps in the site frame (metric ENU for georeferenced sites) with open3d's scalable TSDF volume,
2. extracts the surface (marching cubes) with the splats' colours at its vertices,
3. cleans it (degenerate and duplicate triangles, floaters and small components; no hole filling) and simplifies it
   to the triangle budget (quadric decimation),
4. writes `SITE/collision.ply` (what the simulator loads), `SITE/collision.glb` (any glTF viewer) and
   `SITE/mesh/fusion.json` (the Rust side merges it into `SITE/mesh.json`),
5. with `--reference CLOUD.laz`: brings the cloud into the site frame (its CRS -> WGS84 -> the site's ENU), crops it
   to what the photos see, aligns the residual offset by ICP and scores accuracy / completeness / chamfer.

Frames: `cam_from_world` in views.json is COLMAP's camera-from-world (OpenCV axes), which is also open3d's
`extrinsic`; depth maps are camera-space z in site units (float32 .npy, 0 = no surface); pixel centres at i + 0.5.
"""
