"""Warp kernel of the ray-cast depth oracle (test-support code).

One thread per pixel casts the ray through the pixel centre ``(u, v)`` with camera-space direction
``((u − cx)/fx, (v − cy)/fy, 1)``: its ray parameter is planar depth. Back faces are skipped (the ray
continues past them, up to :data:`MAX_LAYERS` times), matching the rasteriser's back-face culling.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})

#: Most back faces one ray may pass before it gives up (reports a miss).
MAX_LAYERS = 4
#: Ray parameter (metres of planar depth) added when continuing a ray past a back face.
BACKFACE_STEP = wp.constant(1.0e-5)


@wp.kernel
def raycast_planar_depth(
    mesh: wp.uint64,
    origin: wp.vec3,
    rotation: wp.mat33,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    max_depth: float,
    depth: wp.array2d(dtype=float),
    face: wp.array2d(dtype=wp.int32),
):
    v, u = wp.tid()
    direction = rotation * wp.vec3((float(u) - cx) / fx, (float(v) - cy) / fy, 1.0)
    travelled = float(0.0)
    hit_depth = wp.inf
    hit_face = int(-1)
    searching = True
    for _layer in range(wp.static(MAX_LAYERS)):  # unrolled
        if searching:
            hit = wp.mesh_query_ray(mesh, origin + direction * travelled, direction, max_depth - travelled)
            if not hit.result:
                searching = False
            else:
                travelled = travelled + hit.t
                if hit.sign > 0.0:
                    hit_depth = travelled
                    hit_face = hit.face
                    searching = False
                else:
                    travelled = travelled + BACKFACE_STEP
    depth[v, u] = hit_depth
    face[v, u] = hit_face
