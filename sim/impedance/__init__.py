"""The impedance layer: the team input u = [ξ̇_d ; f_d] per robot realised as arm torques (eq. 1), one compiled step.

- :mod:`sim.impedance.layer` — :class:`~sim.impedance.layer.ImpedanceLayer` (its model and workspace, the step a
  loop binds once, the deferred Euler step of ξ_d), ``ArmLayout``, ``compute_object_force``;
- :mod:`sim.impedance.control_map` — the sparse map G from the step's features z to its outputs (u, the commanded
  accelerations, ξ_d⁺, the platform features, the edge values), one writer per term of the law;
- :mod:`sim.impedance.kernels` — the numba kernels of the step (sense, grip kinematics, the linear middle, the torque
  tail) and the run's checks;
- :mod:`sim.impedance.reference` — the plain numpy twin of the step, for the tests.

Import the names from their modules (``from sim.impedance.layer import ImpedanceLayer``): this ``__init__`` imports
nothing, so that a module the layer itself needs (``sim.scene`` takes the kernels) imports a submodule without an
import circle.
"""
