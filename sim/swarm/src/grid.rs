//! A uniform 2-D cell grid over (x, y) for neighbour queries (k nearest, within a radius). Never all pairs:
//! building is O(n log n), a query visits only the cells around the point. Distances are 3-D. A group of at most
//! [`SCAN_MAX`] points is scanned instead (one pass beats the cell lookups there: the 20-UAV confrontation that
//! PPO trains on spent a fifth of its time in them), with the same answers in the same order.

use std::collections::HashMap;

/// Cell lookups dominate neighbour queries: a fast fixed-seed hash (deterministic; nothing iterates the map).
type CellMap = HashMap<u64, (u32, u32), foldhash::fast::FixedState>;

pub struct Grid {
    cell: f64,
    /// (cell key, index into `points`), sorted by key.
    order: Vec<(u64, u32)>,
    ranges: CellMap,
    points: Vec<[f64; 3]>,
    /// The occupied cells' bounding box `(min_ix, max_ix, min_iy, max_iy)`: queries never look outside it
    /// (a k-nearest query in a group smaller than k would otherwise walk every ring up to its radius).
    bbox: (i64, i64, i64, i64),
    /// Queries scan every point instead of visiting cells (a group of at most [`SCAN_MAX`]).
    scan: bool,
}

/// Up to this many points a query scans them all instead of visiting cells.
pub const SCAN_MAX: usize = 48;

#[inline]
fn key(ix: i64, iy: i64) -> u64 {
    ((ix as i32 as u32 as u64) << 32) | (iy as i32 as u32 as u64)
}

#[inline]
pub fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)
}

impl Grid {
    pub fn new(points: Vec<[f64; 3]>, cell: f64) -> Self {
        let scan = points.len() <= SCAN_MAX;
        Self::build(points, cell, scan)
    }

    /// `scan`: the queries scan `points`, so the cells are not built (`order` and `ranges` stay empty).
    fn build(points: Vec<[f64; 3]>, cell: f64, scan: bool) -> Self {
        let cell = cell.max(1e-6);
        let indexed = if scan { &[][..] } else { &points[..] };
        let mut order: Vec<(u64, u32)> = indexed
            .iter()
            .enumerate()
            .map(|(i, p)| {
                (
                    key((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64),
                    i as u32,
                )
            })
            .collect();
        order.sort_unstable();
        let mut bbox = (i64::MAX, i64::MIN, i64::MAX, i64::MIN);
        for p in &points {
            let (ix, iy) = ((p[0] / cell).floor() as i64, (p[1] / cell).floor() as i64);
            bbox = (
                bbox.0.min(ix),
                bbox.1.max(ix),
                bbox.2.min(iy),
                bbox.3.max(iy),
            );
        }
        let mut ranges = CellMap::with_capacity_and_hasher(order.len() / 2 + 1, Default::default());
        let mut start = 0usize;
        for i in 1..=order.len() {
            if i == order.len() || order[i].0 != order[start].0 {
                ranges.insert(order[start].0, (start as u32, i as u32));
                start = i;
            }
        }
        Self {
            cell,
            order,
            ranges,
            points,
            bbox,
            scan,
        }
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn point(&self, i: usize) -> &[f64; 3] {
        &self.points[i]
    }

    #[inline]
    fn cell_of(&self, p: &[f64; 3]) -> (i64, i64) {
        (
            (p[0] / self.cell).floor() as i64,
            (p[1] / self.cell).floor() as i64,
        )
    }

    #[inline]
    fn visit_cell(&self, ix: i64, iy: i64, mut f: impl FnMut(usize)) {
        let (x0, x1, y0, y1) = self.bbox;
        if ix < x0 || ix > x1 || iy < y0 || iy > y1 {
            return;
        }
        if let Some(&(a, b)) = self.ranges.get(&key(ix, iy)) {
            for &(_, i) in &self.order[a as usize..b as usize] {
                f(i as usize);
            }
        }
    }

    /// Indices within `radius` of `p` (3-D), excluding `skip`; unsorted.
    pub fn within(&self, p: &[f64; 3], radius: f64, skip: Option<usize>, out: &mut Vec<usize>) {
        out.clear();
        let r2 = radius * radius;
        if self.scan {
            // The cell walk's order: by cell (x, then y), by index within a cell.
            out.extend(
                (0..self.points.len())
                    .filter(|&i| Some(i) != skip && dist2(&self.points[i], p) <= r2),
            );
            out.sort_by_key(|&i| self.cell_of(&self.points[i]));
            return;
        }
        let (cx, cy) = self.cell_of(p);
        let n = (radius / self.cell).ceil() as i64;
        let (x0, x1, y0, y1) = self.bbox;
        for ix in (cx - n).max(x0)..=(cx + n).min(x1) {
            for iy in (cy - n).max(y0)..=(cy + n).min(y1) {
                self.visit_cell(ix, iy, |i| {
                    if Some(i) != skip && dist2(&self.points[i], p) <= r2 {
                        out.push(i);
                    }
                });
            }
        }
    }

    /// The `k` nearest to `p` (3-D) within `max_radius`, excluding `skip`, sorted by (distance, index).
    pub fn knn(
        &self,
        p: &[f64; 3],
        k: usize,
        max_radius: f64,
        skip: Option<usize>,
        out: &mut Vec<(f64, usize)>,
    ) {
        out.clear();
        if k == 0 || self.points.is_empty() {
            return;
        }
        if self.scan {
            let r2max = max_radius * max_radius;
            out.extend(
                self.points
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| Some(i) != skip)
                    .map(|(i, q)| (dist2(q, p), i))
                    .filter(|&(d, _)| d <= r2max),
            );
            return finish_knn(out, k);
        }
        let (cx, cy) = self.cell_of(p);
        let (x0, x1, y0, y1) = self.bbox;
        // Past the ring that encloses every occupied cell there is nothing left to find.
        let enclosing = (cx - x0).max(x1 - cx).max(cy - y0).max(y1 - cy).max(0);
        let max_ring = ((max_radius / self.cell).ceil() as i64).clamp(1, enclosing.max(1));
        let r2max = max_radius * max_radius;
        for ring in 0..=max_ring {
            let visit = |ix: i64, iy: i64, out: &mut Vec<(f64, usize)>| {
                self.visit_cell(ix, iy, |i| {
                    if Some(i) != skip {
                        let d = dist2(&self.points[i], p);
                        if d <= r2max {
                            out.push((d, i));
                        }
                    }
                });
            };
            if ring == 0 {
                visit(cx, cy, out);
            } else {
                for ix in (cx - ring).max(x0)..=(cx + ring).min(x1) {
                    visit(ix, cy - ring, out);
                    visit(ix, cy + ring, out);
                }
                for iy in (cy - ring + 1).max(y0)..=(cy + ring - 1).min(y1) {
                    visit(cx - ring, iy, out);
                    visit(cx + ring, iy, out);
                }
            }
            if out.len() >= k {
                out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let kth = out[k - 1].0;
                let safe = ring as f64 * self.cell;
                if kth <= safe * safe {
                    out.truncate(k);
                    break;
                }
            }
        }
        finish_knn(out, k);
    }
}

/// Candidates `(squared distance, index)` -> the `k` nearest, sorted by (distance, index), distances rooted.
fn finish_knn(out: &mut Vec<(f64, usize)>, k: usize) {
    out.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    out.truncate(k);
    for e in out.iter_mut() {
        e.0 = e.0.sqrt();
    }
}

/// Connected components of the graph whose edges join points at most `r` apart (grid-accelerated union–find).
/// Components are sorted by their smallest index, and each lists its indices in increasing order.
pub fn connected_components(ps: &[[f64; 3]], r: f64) -> Vec<Vec<usize>> {
    let n = ps.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let grid = Grid::new(ps.to_vec(), r);
    let mut w = Vec::new();
    for (i, p) in ps.iter().enumerate() {
        grid.within(p, r, Some(i), &mut w);
        for &j in &w {
            let (a, b) = (find(&mut parent, i), find(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        let root = find(&mut parent, i);
        groups.entry(root).or_default().push(i);
    }
    groups.into_values().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn knn_and_within_match_brute_force() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let pts: Vec<[f64; 3]> = (0..2000)
            .map(|_| {
                [
                    rng.random::<f64>() * 30.0 - 15.0,
                    rng.random::<f64>() * 30.0,
                    rng.random::<f64>(),
                ]
            })
            .collect();
        let g = Grid::new(pts.clone(), 0.7);
        let mut out = Vec::new();
        let mut w = Vec::new();
        for q in 0..200 {
            let p = pts[q];
            g.knn(&p, 7, 100.0, Some(q), &mut out);
            // Fewer points than k, far from the query: all of them, by distance.
            let few = Grid::new(pts[..5].to_vec(), 0.7);
            let mut all = Vec::new();
            few.knn(&[p[0] + 40.0, p[1], p[2]], 9, 1000.0, None, &mut all);
            assert_eq!(all.len(), 5);
            let mut brute: Vec<(f64, usize)> = (0..pts.len())
                .filter(|&i| i != q)
                .map(|i| (dist2(&pts[i], &p), i))
                .collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            let want: Vec<usize> = brute[..7].iter().map(|e| e.1).collect();
            assert_eq!(out.iter().map(|e| e.1).collect::<Vec<_>>(), want);
            // A small group is scanned: the same answers as the cell walk, in its order.
            let small = &pts[..SCAN_MAX];
            let (walk, scan) = (
                Grid::build(small.to_vec(), 0.7, false),
                Grid::build(small.to_vec(), 0.7, true),
            );
            assert!(scan.scan && Grid::new(small.to_vec(), 0.7).scan);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            walk.within(&p, 8.0, Some(1), &mut a);
            scan.within(&p, 8.0, Some(1), &mut b);
            assert!(a.len() > 2);
            assert_eq!(a, b);
            let (mut a, mut b) = (Vec::new(), Vec::new());
            walk.knn(&p, 5, 10.0, Some(q % SCAN_MAX), &mut a);
            scan.knn(&p, 5, 10.0, Some(q % SCAN_MAX), &mut b);
            assert_eq!(a, b);
            g.within(&p, 1.3, Some(q), &mut w);
            w.sort();
            let mut wb: Vec<usize> = brute.iter().filter(|e| e.0 <= 1.69).map(|e| e.1).collect();
            wb.sort();
            assert_eq!(w, wb);
        }
    }
}
