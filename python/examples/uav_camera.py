"""A UAV's camera into numpy: render the view 10 m above a site's centre, looking north and 20 degrees down, and
run your own detector on the frame (here: the share of pixels something was hit in, and the nearest depth).

    .venv/bin/python python/examples/uav_camera.py [SITE_DIR]   # default: out/demo/site (make demo)
"""

import sys

import numpy as np

import swarmtwin

site = swarmtwin.Site(sys.argv[1] if len(sys.argv) > 1 else "out/demo/site")
ground = float(site.ground_z([[0.0, 0.0]])[0])
eye = [0.0, 0.0, ground + 10.0]
pitch = np.deg2rad(20.0)
cam = {"width": 256, "height": 144, "fov_deg": 90, "position": eye,
       "look_at": [0.0, np.cos(pitch), eye[2] - np.sin(pitch)]}
rgb, depth = site.render([cam])
hit = depth[0] > 0
print(f"frame {rgb.shape[1:]} uint8; {hit.mean():.0%} of pixels hit, nearest {depth[0][hit].min():.1f} m")
