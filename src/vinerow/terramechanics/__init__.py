"""vinerow.terramechanics: wheel-soil interaction (thesis chapter 2.2, issue 6).

- :mod:`~vinerow.terramechanics.soils`: ``Soil``, the ``SOILS`` table (Wong's terrain values), ``get_soil``;
- :mod:`~vinerow.terramechanics.wheel`: ``WheelModel``, ``wheel_forces`` (numba Wong-Reece model with the
  sinkage solve), ``equilibrium_slip``;
- :mod:`~vinerow.terramechanics.reference`: the scipy quad + brentq implementation (tests, benchmark peer);
- :mod:`~vinerow.terramechanics.traction`: ``distribute_torque``, ``slip_at_torque``, ``redistribute_by_slip``.

The submodules are not imported here so that ``import vinerow.terramechanics.soils`` stays free of numba.
See docs/terramechanics.md.
"""
