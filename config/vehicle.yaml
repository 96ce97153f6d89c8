# The vehicle: Table 1 of the paper plus the rotor constants it does not give
# (docs/CONTROL_LAW.md#plant-model, #rotor-mixing-and-input-limits).
# ROS 2 parameter-file layout so the controller and plant_sim nodes read the same file.
# Every number is a double (written with a decimal point) so ROS sees one type per parameter.
/**:
  ros__parameters:
    vehicle:
      mass_kg: 2.0
      inertia_kgm2: [5.745e-3, 5.745e-3, 1.175e-2]     # Ixx, Iyy, Izz (kg*m^2)
      drag_linear_n_s_per_m: [0.01, 0.01, 0.01]        # kx, ky, kz on world velocity
      drag_angular_nm_s_per_rad: [1.49e-3, 1.35e-2, 1.6e-4]   # k1, k2, k3: rotational damping
      gravity_mps2: 9.81
      # Rotor constants: assumptions (not in the paper), 60 N total thrust, thrust/weight ~ 3.
      thrust_coeff_n_s2: 2.98e-5                       # c: thrust of one rotor = c*omega^2
      arm_length_m: 0.225                              # d (m): rotor to centre
      rotor_layout: plus                               # "+" frame (the paper's); or x
      torque_coeff_nm_s2: 1.14e-6                      # one rotor's reaction torque = this*omega^2
      motor_speed_min_radps: 0.0
      motor_speed_max_radps: 709.0
