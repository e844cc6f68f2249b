"""vinerow.terramechanics: wheel-soil interaction (thesis chapter 2.2, issue 6).

- :mod:`~vinerow.terramechanics.soils`: ``Soil``, the ``SOILS`` table (Wong's terrain values), ``get_soil``;
- :mod:`~vinerow.terramechanics.wheel`: ``WheelModel``, ``wheel_forces`` (numba Wong-Reece model with the
  sinkage solve), ``equilibrium_slip``;
- :mod:`~vinerow.terramechanics.reference`: the scipy quad + brentq implementation (tests, benchmark peer);
- :mod:`~vinerow.terramechanics.traction`: ``distribute_torque``, ``slip_at_torque``, ``redistribute_by_slip``.

The names above are exported lazily (``from vinerow.terramechanics import wheel_forces``); the submodules
are not imported here so that ``import vinerow.terramechanics.soils`` stays free of numba.
See docs/terramechanics.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from vinerow import lazy_exports

if TYPE_CHECKING:
    from vinerow.terramechanics.soils import SOILS, Soil, get_soil
    from vinerow.terramechanics.traction import distribute_torque, redistribute_by_slip, slip_at_torque
    from vinerow.terramechanics.wheel import WheelForces, WheelModel, equilibrium_slip, wheel_forces

_EXPORTS = {
    "SOILS": "vinerow.terramechanics.soils",
    "Soil": "vinerow.terramechanics.soils",
    "get_soil": "vinerow.terramechanics.soils",
    "WheelModel": "vinerow.terramechanics.wheel",
    "WheelForces": "vinerow.terramechanics.wheel",
    "wheel_forces": "vinerow.terramechanics.wheel",
    "equilibrium_slip": "vinerow.terramechanics.wheel",
    "distribute_torque": "vinerow.terramechanics.traction",
    "slip_at_torque": "vinerow.terramechanics.traction",
    "redistribute_by_slip": "vinerow.terramechanics.traction",
}
__all__ = [
    "SOILS",
    "Soil",
    "WheelForces",
    "WheelModel",
    "distribute_torque",
    "equilibrium_slip",
    "get_soil",
    "redistribute_by_slip",
    "slip_at_torque",
    "wheel_forces",
]
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
