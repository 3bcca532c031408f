"""The scene: validated geometry (``geometry.Scene``: wall, camera, board, occluder, spots),
the laser spot's irradiance profile (``spot``), hidden targets (``targets``), glyph meshes."""
