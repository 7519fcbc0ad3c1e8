"""Plant realistic one-line bugs in ``kernels/splat.py``, ``kernels/splat_pieces.py``, ``kernels/ulr.py``, ``kernels/project.py``,
``kernels/tally.py``, ``kernels/splat_fast.py``, ``kernels/splat_groups.py``, ``kernels/splat_resolve.py``,
``kernels/splat_points.py`` and ``froxwarp/rendering/``, one at a time, and record which render tests fail (docs/ROBUSTNESS.md has the table this wrote).

    python tests/planted_bugs.py [--out results.json] [BUG_ID ...]

Each bug is (id, file, line, original text, planted text, what it is); the line must still hold the original
text (a line that moved is found by its text where that is unique; otherwise the script says which one moved). The
file is restored with ``git checkout`` after each run, so the script refuses to start while a file of the chosen bugs
has uncommitted changes. Not collected by pytest (no ``test_``
prefix): a run takes 15–40 s per bug on the 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["BUGS", "DEPTH_BUGS", "DEPTH_TESTS", "MODEL_BUGS", "MODEL_TESTS", "TEMPORAL_BUGS", "TEMPORAL_TESTS", "TESTS", "main", "plant"]

ROOT = Path(__file__).resolve().parents[1]
#: The render tests each planted bug runs against.
TESTS = ["tests/test_render.py", "tests/test_render_floors.py", "tests/test_evaluate.py", "tests/test_render_fast_paths.py",
         "tests/test_render_points.py", "tests/test_render_paths.py"]
S, U, P, T, R = "kernels/splat.py", "kernels/ulr.py", "kernels/project.py", "kernels/tally.py", "froxwarp/rendering/renderer.py"
RT, RB, RP, RQ = ("froxwarp/rendering/tables.py", "froxwarp/rendering/buffers.py", "froxwarp/rendering/paths.py",
                  "froxwarp/rendering/points.py")
SP = "kernels/splat_pieces.py"
F, G, V = "kernels/splat_fast.py", "kernels/splat_groups.py", "kernels/splat_resolve.py"
Q = "kernels/splat_points.py"
BUGS = [
    ("S1", SP, 92, "w = wp.float32(1.0) / field.ray_depth[q]", "w = field.ray_depth[q]", "inverted depth: w = z instead of 1/z"),
    ("S2", SP, 127, "wp.float32(1.0) - point[2] * view.target_z", "wp.float32(1.0) + point[2] * view.target_z", "sign flip in the off-plane array-plane crossing"),
    ("S3", SP, 145, "if inv > view.raster.max_inv_depth:", "if inv < view.raster.max_inv_depth:", "flipped near-plane comparison"),
    ("S4", SP, 161, "wp.float32(0.5) * cu[0], wp.float32(0.5) * cv[0]", "cu[0], cv[0]", "pixel footprint doubled (missing 1/2)"),
    ("S5", SP, 186, "need = splat_flag | (key_flags & fallback_flag)", "need = splat_flag", "soft pass ignores the fallback flag"),
    ("S6", S, 120, "                break", "                pass", "missing break: synthetic score = farthest camera without rays"),
    ("S7", SP, 268, "wp.max(wp.float32(1.0) - real_weight, wp.float32(0.0))", "wp.max(real_weight, wp.float32(0.0))", "inverted synthetic weight (real instead of 1 - real)"),
    ("S8", S, 194, "if score[j - 1] > d:", "if score[j - 1] < d:", "flipped comparison in the candidate ranking"),
    ("S9", SP, 280, "threshold = score[k]", "threshold = score[k - 1]", "off-by-one ULR threshold (K-th instead of (K+1)-th)"),
    ("S10", SP, 283, "if score[0] <= view.exact_eps:", "if score[0] >= view.exact_eps:", "flipped exact-camera test"),
    ("S11", SP, 288, "wp.float32(0.0)) / score[i]", "wp.float32(0.0)) * score[i]", "inverted candidate weight (x d instead of / d)"),
    ("S12", SP, 290, "total += wi", "total = wi", "dropped accumulation of the weight total"),
    ("S13", S, 227, "real_weight += gw", "real_weight = gw", "dropped accumulation of the real weight (ray mode)"),
    ("S14", S, 228, "if gw > wp.float32(0.0):", "if gw >= wp.float32(0.0):", "zero-weight rays splatted (> became >=)"),
    ("S15", SP, 356, "wi = view.fallback_weight * weights[i] / total", "wi = weights[i] / total", "fallback layer at full weight"),
    ("S16", SP, 365, "if camera_weight(view, field, cam, s, g) <= wp.float32(0.0):", "if camera_weight(view, field, cam, s, g) > wp.float32(0.0):", "fallback drawn for the weighted cameras instead"),
    ("S17", SP, 325, "color += c_sum * scale", "color = c_sum * scale", "dropped accumulation of the froxel colour"),
    ("S18", SP, 326, "point += p_sum * scale", "point = p_sum * scale", "dropped accumulation of the froxel position"),
    ("S19", SP, 313, "color += synth * (wi / wp.float32(num_synth))", "color += synth * wi", "synthetic colour not divided by their count"),
    ("S20", S, 304, "if weight <= wp.float32(0.0):", "if weight < wp.float32(0.0):", "one-ray froxels: zero weight drawn as a weighted splat"),
    ("S21", SP, 113, "if view.anchor == 0:", "if view.anchor == 1:", "cell and centroid anchors swapped"),
    ("S22", S, 148, "s = array_plane_crossing(view, anchor)", "s = view.target_xy", "array-plane crossing ignored (target centre for every froxel)"),
    ("S23", S, 150, "if view.mode == 1 and view.target_z != wp.float32(0.0):", "if view.mode == 1 and view.target_z == wp.float32(0.0):", "per-froxel ULR threshold only for in-plane targets"),
    ("S24", S, 258, "weights[i] = sw_total(num_synth, real_weight)", "weights[i] = wp.float32(1.0)", "froxel mode: synthetic candidate at full weight"),
    ("S25", S, 181, "num_real += 1", "num_real += 0", "dropped count of real groups"),
    ("S26", S, 286, "cam = field.ray_camera[q]", "cam = field.ray_camera[q] - 1", "off-by-one camera of one-ray froxels"),
    ("U1", U, 36, "if dc < d[4]:", "if dc > d[4]:", "flipped comparison: nearest-five insert"),
    ("U2", U, 39, "if d[j - 1] > dc:", "if d[j - 1] < dc:", "flipped comparison: insertion order"),
    ("U3", U, 53, "thr = d[k]", "thr = d[k - 1]", "off-by-one ULR threshold"),
    ("U4", U, 58, "wsum += wp.max(", "wsum = wp.max(", "dropped accumulation of the weight sum"),
    ("U5", U, 30, "return d * wp.float32(1.0001) + wp.float32(1.0e-7)", "return d * wp.float32(0.9999)", "tie limit below the distance: ties never found"),
    ("U6", U, 88, "wp.float32(0.0)) / d / g[1]", "wp.float32(0.0)) * d / g[1]", "inverted weight (x d instead of / d)"),
    ("U7", U, 80, "if g[2] <= eps:", "if g[2] >= eps:", "flipped exact-camera test"),
    ("U8", U, 86, "return wp.float32(-1.0) / g[1]", "return wp.float32(1.0) / g[1]", "sign of the tied weights"),
    ("U9", U, 71, "for c in range(camera_xy.shape[0]):", "for c in range(camera_xy.shape[0] - 1):", "last camera dropped from the nearest search"),
    ("U10", U, 63, "wsum = -ties", "wsum = ties", "tie marker sign flipped"),
    ("U11", U, 24, "(cxy[0] - s[0]) * (cxy[0] - s[0]) + (cxy[1] - s[1]) * (cxy[1] - s[1])", "(cxy[0] - s[0]) * (cxy[0] - s[0]) + (cxy[1] - s[1]) * (cxy[0] - s[0])", "typo in the squared distance (x for y)"),
    # the render's shortcuts and reused buffers (renderspeed branch): the affine projection, the unrolled 2 × 2
    # z-buffer and soft-blend paths, the early out, the sums the resolve clears, own rays first, froxel lists
    ("P1", P, 136, "u = wp.dot(m0, h)", "u = wp.dot(m1, h)", "affine projection: v's row for u"),
    ("P2", P, 138, "wp.abs(m0[0] * half_u) + wp.abs(m0[1] * half_v)", "wp.abs(m0[0] * half_u) + wp.abs(m0[0] * half_v)", "affine footprint: typo m0[0] for m0[1] (doubles it)"),
    ("P3", P, 209, "return fx1 <= wp.float32(0.0) or fx0 >= w", "return fx0 <= wp.float32(0.0) or fx0 >= w", "early out (box_is_off) drops splats at the left border"),
    ("P4", P, 349, "y + 1, x + 1, cx1 and cy1, key, ring)", "y + 1, x + 1, cx1 and cy0, key, ring)", "unrolled z-buffer (both indexings): wrong core test of the fourth pixel"),
    ("P5", P, 495, "i + width + 1, y + 1, x + 1, wy1, wx1,", "i + width + 1, y + 1, x + 1, wy0, wx1,", "unrolled soft blend (both indexings): wrong tent factor of the fourth pixel"),
    # (P6, the resolve leaving its sums for the next render, went with the clearing: the renderer's resolve is V1's, DIBR zeroes its sums)
    ("P7", P, 242, "if (front & need) == need and front != EMPTY:", "if (front & need) == need:", "soft blend adds to uncovered pixels (never cleared)"),
    ("P8", P, 195, "return wp.ceil(u - r_u), wp.ceil(u + r_u),", "return wp.trunc(u - r_u), wp.trunc(u + r_u),", "ceil as truncation (ceil_box's columns)"),
    ("S27", SP, 136, "if view.affine != 0:", "if view.affine == 0:", "affine shortcut for projective targets"),
    ("S28", S, 81, "if ray_camera[q] == camera:", "if ray_camera[q] == camera - 1:", "own-ray list of the neighbouring camera"),
    ("S29", S, 97, "if q >= ray_begin and q < ray_end:", "if q >= ray_begin:", "own rays of other time windows drawn"),
    ("S31", SP, 137, "if point[2] > view.raster.max_inv_depth:", "if point[2] < view.raster.max_inv_depth:", "flipped near-plane comparison of the affine path"),
    ("S30", S, 282, "slot = f - froxel_begin", "slot = f", "one-ray froxels: render slot ignores the range start"),
    ("T1", T, 141, "== wp.uint64(0):", "!= wp.uint64(0):", "own-ray coverage counts the splats instead"),
    ("R1", RT, 28, "np.flatnonzero(counts == 1)", "np.flatnonzero(counts <= 2)", "two-ray froxels drawn as one-ray froxels too"),
    ("R2", R, 359, "return int(self._count.numpy()[0]) == n", "return int(self._count.numpy()[0]) >= n - 1", "one uncovered pixel still counts as covered"),
    ("R3", RB, 69, "reference_counts(entry[1]) == entry[3]:", "reference_counts(entry[1]) >= entry[3]:", "reuses images a caller still holds"),
    ("R4", R, 327, "if self._ulr_key != (target_xy, blend):", "if self._ulr_key is None:", "ULR weights of the first target kept for all"),
    # the lean one-ray kernels, the camera-group kernels and the bare-array resolves (fastrender branch)
    ("F1", F, 58, "splat_id = q", "splat_id = f", "lean one-ray kernel: froxel index as the ray id"),
    ("F2", P, 179, "in_span(x0 + wp.float32(1.0), u_lo, u_hi)", "in_span(x0, u_lo, u_hi)", "shared footprint piece (quad_core): off-by-one column, the second column's core test on the first"),
    ("F3", P, 186, "tent_weight(x0 + wp.float32(1.0), sp[0], big_u)", "tent_weight(x0, sp[0], big_u)", "shared weight piece (quad_tent): the second column's tent weight of the first"),
    ("G1", G, 154, "if rank[j - 1] > r:", "if rank[j - 1] < r:", "grouped ranking: insertion order flipped"),
    ("G2", G, 169, "chosen[found] = g0 + bits_below(mask, c)", "chosen[found] = g0 + bits_below(mask, c) + 1", "camera-mask walk: off-by-one group of a camera"),
    ("G3", G, 108, "return wp.int32(wp.bit_count(mask[0])) + ", "return ", "group index of cameras >= 64 ignores the mask's lower half"),
    ("G4", G, 253, "while q < group_first[gi + 1]:", "while q < group_first[gi + 1] - 1:", "grouped ray mode: the last own ray of each group not drawn"),
    ("V1", V, 77, "rows[i] = vec4l(wp.int64(0), wp.int64(0), wp.int64(0), wp.int64(0))", "pass", "soft resolve leaves the sums for the next render"),
    ("R5", RP, 101, "and one_ray.chunked and not multi_drawn)", "and one_ray.chunked)", "froxel mode: ray ids although multi-ray froxels are drawn"),
    ("R6", R, 271, "self._camera_weights.numpy() > 0.0", "self._camera_weights.numpy() > 0.5", "grouped ray mode: the weighted-camera list drops small weights"),
    # mode="points" (points branch): one pixel per froxel, the branch-free resolve and its 3 x 3 crack fill
    ("Q1", Q, 78, "x = wp.floor(wp.dot(m0, h) + wp.float32(0.5))", "x = wp.floor(wp.dot(m0, h))", "points: truncation instead of the nearest pixel"),
    ("Q2", Q, 80, "wp.min(wp.min(x, x_max - x), wp.min(y, y_max - y))", "wp.min(x, wp.min(y, y_max - y))", "points: no right-edge test (a point wraps into the next row)"),
    ("Q3", Q, 85, "inv = p[2] * inv_p2", "inv = p[2]", "points off the plane: source inverse depth in the key"),
    ("Q4", Q, 112, "y1 = wp.min(y + 1, height - 1)", "y1 = wp.min(y, height - 1)", "crack fill never reads the row below"),
    ("Q5", Q, 143, "depth[i] = wp.float32(1.0) / key_inverse_depth(key)", "depth[i] = key_inverse_depth(key)", "points: inverse depth written as depth"),
    ("R7", RQ, 30, "if not self.has_multi and field.num_froxels:", "if field.num_froxels:", "points: ray colours read as froxel colours in a field of multi-ray froxels"),
    # the anchor render (anchor branch): lean kernels of synthetic one-ray froxels for affine views, the grouped
    # ray-mode shortcut past the ranking and fallback layer, the 2 x 2 paths' non-negative indices
    ("F4", F, 39, "if point[2] > view.raster.max_inv_depth:", "if point[2] < view.raster.max_inv_depth:", "synthetic affine lean kernels: flipped near-plane test"),
    ("G5", G, 268, "if holds(mask, c0):", "if not holds(mask, c0):", "grouped shortcut taken where the froxel lacks the target camera (its fallback dropped)"),
    ("G6", G, 269, "s)) <= view.exact_eps:", "s)) >= view.exact_eps:", "grouped shortcut taken off the target ray (fallback layer dropped in novel views)"),
    ("R8", RP, 77, '("fast", "affine"), "one_ray_synthetic_affine"', '("fast",), "one_ray_synthetic_affine"', "path table: affine-only lean kernels used for projective targets"),
    ("P9", P, 340, "width = wp.max(zbuffer.shape[1], 0)", "width = wp.max(zbuffer.shape[0], 0)", "2x2-first z-buffer: image height as its row stride"),
    # the shared pieces of the splat kernel family (issue 28: each must fail a test on every path that uses it):
    # z-test, weight, footprint, accumulate, coverage, a group's rays
    ("Z1", P, 243, "return inv_depth >= raster.inv_factor", "return inv_depth <= raster.inv_factor", "shared z-test piece (soft_z_test): flipped"),
    ("W1", P, 250, "return weight * wy * wx * raster.fixed_scale", "return weight * wy * raster.fixed_scale", "shared weight piece (blend_weight): the column's tent term dropped"),
    ("W2", P, 250, "return weight * wy * wx * raster.fixed_scale", "return wy * wx * raster.fixed_scale", "shared weight piece (blend_weight): the splat's own weight dropped"),
    ("FP2", P, 180, "in_span(y0 + wp.float32(1.0), v_lo, v_hi)", "in_span(y0 + wp.float32(2.0), v_lo, v_hi)", "shared footprint piece (quad_core): off-by-one row"),
    ("FP3", P, 149, "return wp.int32(wp.min(wp.max(f0, wp.float32(0.0)), n))", "return wp.int32(wp.min(wp.max(f0 - wp.float32(1.0), wp.float32(0.0)), n))", "shared footprint piece (span_first): one pixel too many on the left"),
    ("A1", P, 258, "wp.atomic_add(accum, y, x, 2, wp.int64(color[2] * wgt))", "wp.atomic_add(accum, y, x, 2, wp.int64(color[1] * wgt))", "shared accumulate piece: blue sums green"),
    ("A2", P, 265, "wp.int64(color[2] * wgt),", "wp.int64(color[1] * wgt),", "shared accumulate piece (flat sums): blue sums green"),
    ("M1", P, 535, "    mask[i] = wp.uint8(1)", "    mask[i] = wp.uint8(2)", "shared coverage piece (mark_coverage): covered pixels marked filled"),
    ("DR1", SP, 243, "    while q < end:  # a while loop", "    while q < end - 1:  # a while loop", "shared ray-run piece (draw_ray_run): a group's last ray not drawn"),
]

#: Bugs in the depth estimator's sweep, cost and slice selection, run against its own tests.
DEPTH_TESTS = ["tests/test_depth_estimation.py"]
SC, SA = "kernels/stereo_cost.py", "kernels/stereo_aggregate.py"
DEPTH_BUGS = [
    ("D1", SC, 288, "wd = w_first + wp.float32(d) * w_step", "wd = w_first + wp.float32(d + 1) * w_step", "off-by-one sweep slice"),
    ("D2", SC, 213, "wp.floor(x + wp.float32(0.5))", "wp.floor(x)", "nearest pixel truncated instead of rounded"),
    ("D3", SC, 218, "wp.abs(d[1]) + wp.abs(d[2])", "wp.abs(d[1])", "blue channel left out of the plain cost"),
    ("D4", SC, 311, "sums[k] / counts[k] + s.occlusion_margin", "sums[k] + s.occlusion_margin", "half-array sum, not mean"),
    ("D5", SC, 194, "fx = x - wp.float32(x0)", "fx = wp.float32(0.0)", "bilinear samples taken at the left pixel"),
    ("D6", SC, 224, "bilinear(rgb, base, w, x, y, x0, y0) * gain - ref_rgb", "bilinear(rgb, base, w, x, y, x0, y0) - ref_rgb", "exposure gain not applied to the view"),
    ("D7", SC, 277, "* s.dw - half * w_step", "* s.dw + half * w_step", "fine sweep not centred on the coarse winner"),
    ("D8", SC, 297, "if vc >= wp.float32(0.0):", "if vc > wp.float32(0.0):", "a perfect match (cost 0) counted as unseen"),
    ("D9", SA, 209, "(cm - cp) / denom", "(cp - cm) / denom", "coarse parabola offset of the wrong sign"),
    ("D10", SA, 290, "first + subdiv * (c_p - c_q)", "first + subdiv * (c_q - c_p)", "neighbour's fine slice shifted the wrong way"),
    ("D11", SA, 190, "        if value < c1:", "        if value > c1:", "winner-take-all picks the worst slice"),
    ("D12", SA, 307, "(cm - cp) / denom", "(cp - cm) / denom", "fine parabola offset of the wrong sign"),
    ("D13", SA, 108, "scratch[prev + d + 1] + p1", "scratch[prev + d + 1]", "SGM: a one-slice step is free on one side"),
]


#: Bugs in the 5D path's per-point temporal analysis and its window-layer reduction (issue 25), run against the
#: numpy oracles and the fig. 9 known answers.
TEMPORAL_TESTS = ["tests/test_temporal_oracle.py"]
TK, TR = "kernels/temporal.py", "kernels/temporal_reduce.py"
#: The model-choice classifier (issue 29): a bug in its fit or its test statistics must fail tests/test_model_select.py.
MODEL_TESTS = ["tests/test_model_select.py"]
MS = "kernels/model_select.py"
MODEL_BUGS = [
    ("MS1", MS, 339, "return delta > nu * chi2_ratio(nu, z)", "return delta < nu * chi2_ratio(nu, z)", "flipped direction test"),
    ("MS2", MS, 237, "wz = w * z[i]", "wz = z[i]", "camera weights dropped from the Gram matrix"),
    ("MS3", MS, 324, "if rss[ch] / dof > tol * tol", "if rss[ch] / wp.float64(m) > tol * tol", "fit test divides by rays, not dof"),
    ("MS4", MS, 271, "rss -= wp.vec3d(lo[Y0, j]", "rss += wp.vec3d(lo[Y0, j]", "sequential sums of squares added, not removed"),
]
TEMPORAL_BUGS = [
    ("TC1", TK, 176, "for p in range(first, last):", "for p in range(first, last - 1):", "off-by-one slice grouping: each point's last time slice left out"),
    ("TC2", TK, 89, "if p > 0 and", "if p > 1 and", "off-by-one point marks: the second sorted froxel always starts a new point"),
    ("TC3", TK, 116, "wp.int32(sort_key & _T_MASK) % subdivisions", "wp.int32(sort_key & _T_MASK) / subdivisions", "trigger phase = frame instead of t mod subdivisions"),
    ("TC4", TK, 183, "if m >= params.min_rays:", "if m > params.min_rays:", "wrong comparison: a slice of exactly min_rays rays unusable"),
    ("TC5", TK, 191, "if seen > 0 and seen < params.frames:", "if seen > 1 and seen < params.frames:", "dropped case: a point seen in one frame only is no occupancy change"),
    ("TC6", TK, 194, "centre = total / wp.float64(used_ph)", "centre = total / wp.float64(seen)", "wrong phase mean: slices of too few rays counted"),
    ("TC7", TK, 204, "dof_sum += used_ph - 1", "dof_sum += used_ph", "degrees of freedom one too many per phase"),
    ("TC8", TK, 227, "within / wp.float64(within_rays - used)", "within / wp.float64(within_rays)", "pooled within-slice variance divided by the rays, not their degrees of freedom"),
    ("TC9", TK, 228, "allowance = inv_n / wp.float64(used) *", "allowance = inv_n *", "noise allowance: the sum of 1/n_t, not its mean"),
    ("TC10", TK, 235, "wp.max(params.noise_var, s_w[c])", "wp.min(params.noise_var, s_w[c])", "the smaller of sensor noise and within-slice spread"),
    ("TC11", TK, 215, "point_state[pt] = TOO_FEW_SLICES", "point_state[pt] = TOO_FEW_RAYS", "swapped state: too few slices reported as too few rays"),
    ("TC12", TK, 259, "if cls == LAMBERTIAN or cls == OUTLIER:", "if cls == LAMBERTIAN:", "dropped case: outlier froxels undetermined instead of lambertian"),
    ("TC13", TK, 262, "result = NON_LAMBERTIAN_STATIC + changing", "result = NON_LAMBERTIAN_CHANGING - changing", "swapped class values: non-lambertian static and changing"),
    ("TC14", TK, 240, "wp.float32(wp.sqrt(worst))", "wp.float32(worst)", "RMS change reported as its square"),
    ("TC15", TK, 133, "display, ray_outlier, True)", "display, ray_outlier, False)", "outlier rays in the slice means (first pass)"),
    ("TC16", TK, 237, "flags = flags | COLOR_CHANGED", "flags = COLOR_CHANGED", "a colour change drops the occupancy reason"),
    ("TR1", TR, 45, "for r in range(first, s):", "for r in range(first + 1, s):", "off-by-one first-of-phase: the point's second froxel of phase 0 also stored"),
    ("TR2", TR, 73, "if point_state[p] == STATIC:", "if point_state[p] >= STATIC:", "wrong comparison: changing points merged too"),
    ("TR3", TR, 78, "if reduced_counts[f] != 1 or full_counts[f] == 1:", "if reduced_counts[f] != 1:", "dropped case: one-ray froxels averaged into a mean ray"),
    ("TR4", TR, 85, "rays += reduced_counts[point_froxels[s]]", "rays += full_counts[point_froxels[s]]", "wrong count: one frame's rays before reduction"),
    ("TR5", TR, 234, "w = wp.float64(full_counts[f])", "w = wp.float64(1.0)", "wrong mean: merged statistics unweighted"),
    ("TR6", TR, 148, "if k >= c:", "if k > c:", "wrong comparison: a camera never found in an earlier froxel (counted again)"),
    ("TR7", TR, 239, "z_hi = wp.max(z_hi, src.depth_range[f][1])", "z_hi = wp.min(z_hi, src.depth_range[f][1])", "depth range: far end of the intersection, not the union"),
    ("TR8", TR, 240, "if full_counts[f] > full_counts[best]:", "if full_counts[f] < full_counts[best]:", "class and label of the smallest froxel"),
    ("TR9", TR, 252, "wp.int64(WINDOW_SLICE))", "wp.int64(WINDOW_SLICE - 1))", "off-by-one window slice"),
    ("TR10", TR, 366, "inv_depth += w / wp.float64(ray_depth[q])", "inv_depth += wp.float64(1.0) / wp.float64(ray_depth[q])", "mean ray depth: unweighted inverse depths"),
    ("TR11", TR, 368, "color[c] / total, round_to_int)", "color[c] / total, 0)", "mean ray colour truncated, not rounded (uint8)"),
    ("TR12", TR, 250, "(wp.cw_mul(sf, sf) + wp.cw_mul(d, d))", "wp.cw_mul(sf, sf)", "merged spread without the spread of the froxels' means"),
    ("TR13", TR, 265, "src.majority_label[best]", "src.majority_label[f0]", "label of the first froxel, not the largest"),
    ("TR14", TR, 237, "centroid += w * wp.vec3d(src.centroid_ref[f])", "centroid += w * wp.vec3d(src.centroid_ref[f0])", "centroid of the first froxel (typo f0)"),
    ("TR15", TR, 191, "for r2 in range(first, s):", "for r2 in range(first, s - 1):", "off-by-one camera search: the previous froxel not searched"),
    ("TR16", TR, 189, "if q == begin or ray_camera[q - 1] != c:", "if q >= begin:", "dropped case: a camera's second ray in a froxel counted again"),
    ("TR17", TR, 160, "if ray_camera[a + i] != ray_camera[b + i]:", "if ray_camera[a + i] != ray_camera[a + i]:", "typo: froxels of as many rays taken for the same cameras"),
]


def run_tests(files: list[str]) -> dict:
    """pytest on ``files``: exit code, failed test ids, the summary line and wall seconds."""
    start = time.time()
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rf", *files], cwd=ROOT,
                       capture_output=True, text=True, timeout=900)
    lines = p.stdout.strip().splitlines()
    return {"rc": p.returncode, "failed": re.findall(r"^FAILED (\S+)", p.stdout, re.M),
            "summary": lines[-1] if lines else p.stderr[-300:], "seconds": round(time.time() - start, 1)}


def plant(bug: tuple, tests: list[str] = TESTS) -> dict:
    """Plant one bug, run ``tests``, restore the file; the result of :func:`run_tests` plus the bug."""
    bid, file, line, old, new, what = bug
    path = ROOT / file
    text = path.read_text().splitlines(keepends=True)
    if line > len(text) or text[line - 1].count(old) != 1:
        hits = [i + 1 for i, t in enumerate(text) if t.count(old) == 1]
        if len(hits) != 1:
            raise SystemExit(f"{bid}: {file}:{line} no longer holds {old!r} (found at {hits or 'no line'}); update BUGS")
        line = hits[0]
    text[line - 1] = text[line - 1].replace(old, new)
    path.write_text("".join(text))
    try:
        result = run_tests(tests)
    finally:
        subprocess.run(["git", "checkout", "--", file], cwd=ROOT, check=True)
    return {**result, "file": file, "line": line, "old": old, "new": new, "what": what}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ids", nargs="*", help="bug ids (default: all)")
    ap.add_argument("--out", default="planted_bugs.json", help="results JSON")
    args = ap.parse_args(argv)
    chosen = [bug for bug in BUGS + DEPTH_BUGS + TEMPORAL_BUGS + MODEL_BUGS if not args.ids or bug[0] in args.ids]
    files = sorted({bug[1] for bug in chosen})
    if files and subprocess.run(["git", "diff", "--quiet", "--", *files], cwd=ROOT).returncode:
        raise SystemExit(f"one of {', '.join(files)} has uncommitted changes: commit them first (each bug is undone "
                         "with git checkout)")
    results = {}
    for bug in chosen:
        tests = (DEPTH_TESTS if bug in DEPTH_BUGS else TEMPORAL_TESTS if bug in TEMPORAL_BUGS
                 else MODEL_TESTS if bug in MODEL_BUGS else TESTS)
        results[bug[0]] = r = plant(bug, tests)
        print(f"{bug[0]:4s} {file_line(bug)}: {bug[5]} -> {r['summary']}", flush=True)
        Path(args.out).write_text(json.dumps(results, indent=1))
    survived = [k for k, r in results.items() if not r["failed"]]
    print(f"{len(results) - len(survived)} of {len(results)} caught; survived: {survived or 'none'}")
    return 0


def file_line(bug: tuple) -> str:
    return f"{bug[1]}:{bug[2]}"


if __name__ == "__main__":
    sys.exit(main())
