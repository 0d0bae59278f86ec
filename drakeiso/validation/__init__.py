"""Validation tooling, kept apart from the library: the library never imports this package.

* :mod:`drakeiso.validation.peers`: independent implementations of the release-test and FPS
  equations (scipy ``solve_ivp``, OpenSeesPy) that cross-check the Drake models.
* :mod:`drakeiso.validation.synth`: synthetic release tests with a known hidden effect, the
  test bed of the diagnosis.
* :mod:`drakeiso.validation.layouts`: the same for buildings documented bearing by bearing,
  under real-data conditions (per-bearing nominal errors, offsets, OpenSees data).
* :mod:`drakeiso.validation.reference`: the augmented formulation of Almazán & De la Llera
  (2002) for structures on frictional pendulum isolators (pure numpy).

Tests and scripts import these modules; the installed commands do not.
"""
