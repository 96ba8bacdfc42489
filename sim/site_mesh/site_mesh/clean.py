"""Clean-up of the fused surface: degenerate and duplicate triangles, floaters and small components (trimesh), then
quadric decimation to the triangle budget (open3d). No hole filling: a hole in the fusion is a place no view saw."""

import numpy as np
import open3d as o3d
import trimesh


def to_trimesh(mesh: o3d.geometry.TriangleMesh) -> trimesh.Trimesh:
    colours = np.asarray(mesh.vertex_colors)
    vc = (np.clip(colours, 0, 1) * 255).round().astype(np.uint8) if len(colours) else None
    return trimesh.Trimesh(np.asarray(mesh.vertices), np.asarray(mesh.triangles), vertex_colors=vc, process=True)


def to_open3d(m: trimesh.Trimesh) -> o3d.geometry.TriangleMesh:
    out = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(np.asarray(m.vertices, dtype=np.float64)),
                                    o3d.utility.Vector3iVector(np.asarray(m.faces, dtype=np.int32)))
    vc = np.asarray(m.visual.vertex_colors)[:, :3] / 255.0
    out.vertex_colors = o3d.utility.Vector3dVector(vc.astype(np.float64))
    return out


def remove_bad_triangles(m: trimesh.Trimesh) -> dict:
    """Drop zero-area and repeated triangles and unreferenced vertices; returns the counts removed."""
    before = len(m.faces)
    m.update_faces(m.nondegenerate_faces(height=1e-9))
    degenerate = before - len(m.faces)
    before = len(m.faces)
    m.update_faces(m.unique_faces())
    duplicate = before - len(m.faces)
    m.remove_unreferenced_vertices()
    return {"degenerate": degenerate, "duplicate": duplicate}


def drop_small_components(m: trimesh.Trimesh, min_share: float, min_triangles: int = 20) -> dict:
    """Keep the connected components whose area is at least `min_share` of the largest one's (and that have at
    least `min_triangles` triangles): floaters in the air and specks are separate small components."""
    if len(m.faces) == 0:
        return {"components": 0, "components_kept": 0, "triangles_dropped": 0}
    labels = trimesh.graph.connected_component_labels(m.face_adjacency, node_count=len(m.faces))
    area = np.bincount(labels, weights=m.area_faces)
    count = np.bincount(labels)
    keep_label = (area >= min_share * area.max()) & (count >= min_triangles)
    keep_label[np.argmax(area)] = True
    keep = keep_label[labels]
    dropped = int((~keep).sum())
    m.update_faces(keep)
    m.remove_unreferenced_vertices()
    return {"components": int(len(area)), "components_kept": int(keep_label.sum()), "triangles_dropped": dropped}


def simplify(m: trimesh.Trimesh, max_triangles: int) -> trimesh.Trimesh:
    if len(m.faces) <= max_triangles:
        return m
    o = to_open3d(m).simplify_quadric_decimation(target_number_of_triangles=int(max_triangles))
    return to_trimesh(o)


def crop(m: trimesh.Trimesh, bounds: np.ndarray) -> int:
    """Drop triangles with a corner outside the site's box (what the views saw beyond the site); returns how many."""
    inside = np.all((m.vertices >= bounds[0]) & (m.vertices <= bounds[1]), axis=1)
    keep = inside[m.faces].all(axis=1)
    m.update_faces(keep)
    m.remove_unreferenced_vertices()
    return int((~keep).sum())


def clean(mesh: o3d.geometry.TriangleMesh, max_triangles: int, min_component: float,
          bounds: np.ndarray | None = None) -> tuple[trimesh.Trimesh, dict]:
    m = to_trimesh(mesh)
    stats = {"raw_triangles": int(len(mesh.triangles))}
    stats["outside_bounds"] = crop(m, bounds) if bounds is not None else 0
    stats.update(remove_bad_triangles(m))
    stats.update(drop_small_components(m, min_component))
    m = simplify(m, max_triangles)
    after = remove_bad_triangles(m)
    stats["degenerate"] += after["degenerate"]
    stats["duplicate"] += after["duplicate"]
    return m, stats
