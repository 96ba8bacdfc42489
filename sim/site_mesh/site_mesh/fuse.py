"""TSDF fusion of the rendered depth maps (open3d's hashed voxel-block grid, `o3d.t.geometry.VoxelBlockGrid`) and
marching cubes.

open3d 0.20's legacy `ScalableTSDFVolume` extracts no surface on the CPU wheel (measured: 0 triangles from a plane
seen head-on, while the uniform volume and the voxel-block grid both find it), so the voxel-block grid is used.
"""

import numpy as np
import open3d as o3d

from .errors import MeshError
from .views import ViewSet


def fuse(views: ViewSet, voxel: float, sdf_trunc: float, min_weight: float,
         progress) -> tuple[o3d.geometry.TriangleMesh, dict]:
    """Integrate every view; returns the raw surface (vertex colours from the renders) and per-view statistics.

    `min_weight`: marching cubes only where the voxel's weight (one per view that observed it) exceeds this: 1.5
    keeps what two or more views saw; a floater or a wall seen head-on by one view only goes.
    """
    dev = o3d.core.Device("CPU:0")
    block_res = 8
    vbg = o3d.t.geometry.VoxelBlockGrid(
        attr_names=("tsdf", "weight", "color"), attr_dtypes=(o3d.core.float32, o3d.core.float32, o3d.core.float32),
        attr_channels=((1), (1), (3)), voxel_size=float(voxel), block_resolution=block_res, block_count=100_000,
        device=dev)
    trunc_voxels = float(sdf_trunc / voxel)
    n = len(views.views)
    valid_total = 0
    pixels_total = 0
    used = 0
    for k, v in enumerate(views.views):
        progress.progress("fuse", k, n, v.name)
        depth = v.depth()
        valid = int(np.count_nonzero(depth))
        valid_total += valid
        pixels_total += depth.size
        if valid == 0:
            progress.log("debug", f"view {v.name}: no valid depth, skipped")
            continue
        used += 1
        # The voxel-block grid takes pixel u in [i, i + 1) as pixel i (it floors), i.e. centres at i + 0.5 as ours:
        # the principal point goes in unchanged (measured: a half-pixel shift biases surfaces by ~0.3 px footprint).
        k_mat = o3d.core.Tensor([[v.fx, 0.0, v.cx], [0.0, v.fy, v.cy], [0.0, 0.0, 1.0]],
                                o3d.core.float64)
        ext = o3d.core.Tensor(v.cam_from_world, o3d.core.float64)
        d_img = o3d.t.geometry.Image(o3d.core.Tensor(depth))
        c_img = o3d.t.geometry.Image(o3d.core.Tensor(v.rgb().astype(np.float32) / 255.0))
        coords = vbg.compute_unique_block_coordinates(d_img, k_mat, ext, 1.0, float(views.depth_trunc),
                                                      trunc_voxels)
        vbg.integrate(coords, d_img, c_img, k_mat, k_mat, ext, 1.0, float(views.depth_trunc), trunc_voxels)
    progress.progress("fuse", n, n, "marching cubes")
    stats = {"views_used": used, "valid_depth_share": valid_total / max(pixels_total, 1)}
    if valid_total == 0:
        raise MeshError("empty_fusion", "every rendered depth map is empty (the splats cover no pixel at the "
                        "median-depth threshold)", "check SITE/splats.ply: train longer (`swarmtwin train SITE`) "
                        "or look at SITE/mesh/views/*.png", str(views.path))
    tmesh = vbg.extract_triangle_mesh(weight_threshold=float(min_weight))
    mesh = tmesh.to_legacy()
    if len(mesh.triangles) == 0:
        raise MeshError(
            "empty_fusion", f"the TSDF holds no surface although {stats['valid_depth_share']:.0%} of the pixels "
            f"have depth: the voxel ({voxel:g}) is probably too large or too small for the scene "
            f"(depth range up to {views.depth_trunc:g}), or too few views overlap (min weight {min_weight:g})",
            "pass --voxel-m of about 1/300 of the site's extent (or leave it to auto), or lower --min-weight",
            str(views.path))
    return mesh, stats
