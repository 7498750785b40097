"""Depth from light: photometric stereo, light calibration, normal integration, structured light, time-of-flight.

One concept per module:

- :mod:`.lights` checks light directions (count, unit length, not coplanar) and converts frames;
- :mod:`.photometric` Lambertian least squares (Woodham 1980) and its robust, trimmed variant;
- :mod:`.chrome_sphere` light directions from the highlights on a mirror sphere;
- :mod:`.diligent` reads a DiLiGenT-style folder;
- :mod:`.render` renders Lambertian scenes with exact normals (for tests and studies);
- :mod:`stereodepth.geometry.normals` (shared with multi-view stereo): angular error, normal maps as images,
  gradients of a normal field;
- :mod:`.mesh` a depth map as a PLY triangle mesh;
- :mod:`.integration` (package) Frankot-Chellappa, masked Poisson and bilateral normal integration;
- :mod:`.structured_light` (package) Gray / binary codes, phase shifting, random dots, triangulation, simulator;
- :mod:`.tof` (package) continuous-wave and pulsed time-of-flight, filters, simulator.

Frames: every normal and light direction here is in the camera frame of the package (x right, y down, z forward,
away from the camera), so a surface facing the camera has ``n_z < 0`` and a light behind the camera has ``l_z < 0``.
The DiLiGenT files use x right, y up, z towards the viewer; :mod:`.diligent` converts on load.
"""
