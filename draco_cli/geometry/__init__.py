"""Geometry, one concept a module, pure numpy (docs/CONVENTIONS.md):

- camera: pinhole maths (projection, back-projection, rays, look-at);
- intrinsics: intrinsics files, their formats and the named presets;
- similarity: Umeyama fits of NOCS frames (fit_similarity, FrameFit, pair sampling);
- pose: 7-DoF pose and size from NOCS correspondences (Umeyama inside LO-RANSAC);
- boxes: oriented boxes of posed objects;
- depth_scale: the depth factor that makes one object's posed centres agree across views.

Training, the renderer, evaluation and the runtime import from here; nothing here
imports them.
"""
