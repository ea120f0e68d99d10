"""Muscle paths of the lower limb: length and exact moment arms from points on the segments.

A muscle path is an ordered list of points, each fixed in a segment frame of
the Human 36 body (origin, via points, insertion; some points active only
over a range of one joint angle, some moving with one); its length is the
sum of the straight segments between consecutive active points, and its
moment arms are the exact r = -dL/dq through the kinematic chain. The data
are OpenSim's gait2392 (Delp et al. 1990, IEEE TBME 37:757) in
``config/lower_limb.yaml``, scaled to the subject. One module per job:

- :mod:`~fes_sim.body.paths.spline`: the source model's cubic splines
  (:func:`~fes_sim.body.paths.spline.fmm_spline`, the compiled
  :func:`~fes_sim.body.paths.spline.spline_at`) and
  :class:`~fes_sim.body.paths.spline.JointFunction`, a spline of a joint angle;
- :mod:`~fes_sim.body.paths.model`: the path model's data (``PathPoint``,
  ``MusclePathSpec``, ``MuscleProperties``, ``ScaledProperties``,
  ``SourceModel``, ``SegmentScales``);
- :mod:`~fes_sim.body.paths.config`: the lower-limb file read, checked and
  mapped to the Human 36 frames (``read_config``, ``select``,
  ``parse_paths``);
- :mod:`~fes_sim.body.paths.kernels`: the compiled kernels over flat arrays
  (``PathArrays``, ``path_kinematics`` and its variants, strains, torques,
  ``pack``/``unpack``, ``moving_parts``) and the equations they compute;
- :mod:`~fes_sim.body.paths.geometry`: ``PathGeometry``, the paths of both
  legs on one subject, built from the file, with its evaluation and the
  scaled muscle properties;
- :mod:`~fes_sim.body.paths.binding`: ``MusclePaths`` (a scenario's paths
  and rest lengths) and ``BodyPaths`` (bound to a Body, for the engine and
  the nodes).

The DEMAR constants of a path muscle follow from its scaled properties by
the rule of :mod:`fes_sim.scenario.path_muscles`. Callers import each name
from the module that defines it.
"""
