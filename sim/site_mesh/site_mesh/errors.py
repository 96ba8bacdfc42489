"""Errors the user can act on (the same event protocol as stage 1: code, message, hint, path)."""

from drone_sfm.errors import ReconError


class MeshError(ReconError):
    """A failure of the mesh stage that the user can fix; `hint` says how."""
