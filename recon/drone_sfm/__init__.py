"""swarmtwin stage 1: an image folder -> a metric, gravity-aligned COLMAP sparse model.

Modules, in the order the pipeline runs them: `images` (scan, validate, downscale with EXIF kept right), `exif`,
`features` (SIFT into the database, one camera per make/model/size, GPS pose priors), `matching` (automatic matcher
choice), `mapping` (incremental, global fallback), `georeference` (GPS -> ENU, or up-vector estimate), `report`.
`pipeline` strings them together with resume; `cli` is the command line the Rust CLI calls.
"""

__version__ = "0.1.0"
