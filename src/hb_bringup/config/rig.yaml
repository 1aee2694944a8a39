# Parameters of the hydrostatic bearing rig (SI units; see the README's parameter tables).
# Loaded by every node: `--ros-args --params-file rig.yaml`. Values under /** are shared
# by all nodes, so the operating point and the valve model are set once.
/**:
  ros__parameters:
    control_period: 0.001            # s, T (paper: 1 ms sampling)
    supply_pressure: 3.0e+6          # Pa, P_s (Table 1: 30 bar)
    bias_pressure: 1.5e+6            # Pa, P_0 = P_s / 2: equal headroom to 0 and P_s
    valve_numerator: [3300.9, 5609.6]        # bar/V, G(s) of Eq. 12
    valve_denominator: [1.0, 943.8, 1132.7]

sim_plant:
  ros__parameters:
    # timing_mode (lockstep | realtime) is not set here: the launch argument or
    # `-p timing_mode:=realtime` sets it, and a node section here would outrank both.
    duration: 0.0                    # s, 0 = run until stopped
    load_profile: step               # none | step | rotating | milling | unbalance | ramp | recorded
    load_magnitude: 100.0            # N, W (Table 1)
    load_angle_deg: 35.0             # deg, theta (Table 1)
    load_start: 0.1                  # s
    load_duration: 0.5               # s
    noise_displacement_std: 0.0      # m
    noise_velocity_std: 0.0          # m/s
    noise_pressure_std: 0.0          # Pa
    noise_seed: 0
    command_delay: 1                 # samples: a command acts from the sample after the one it answers (the rig's)

sfc_controller:
  ros__parameters:
    # the robust default (docs/robustness.md): LQR on the isotropic soft film, one sample of delay
    design_method: lqr               # pole_placement: the paper's (poles below); fragile, see docs/robustness.md
    design_film: isotropic_soft
    design_delay: 1                  # samples
    lqr_displacement_weight: 1.0e+12     # 1/m^2
    lqr_velocity_weight: 1.0e+8          # s^2/m^2
    lqr_integral_weight: 3.0e+15         # 1/(m s)^2
    lqr_pressure_weight: 1.0e-8          # 1/Pa^2
    poles: [-84.0, -84.001, -84.002, -84.003]   # rad/s, the paper's (pole_placement only)
    integral_action: true
    integral_poles: [-60.0, -60.001]            # rad/s
    load_feedforward: true

valve_driver:
  ros__parameters:
    rolloff_corner: 2000.0           # rad/s
    voltage_min: 0.0                 # V
    voltage_max: 10.0                # V
    watchdog_timeout: 0.05           # s
