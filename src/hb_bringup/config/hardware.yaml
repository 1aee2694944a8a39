# The hardware plant (driver of the rig's real-time I/O target over UDP) and the rig
# emulator that plays that target on loopback. Given after rig.yaml (whose /** values,
# the control period, pressures and valve model, both read):
#   --ros-args --params-file rig.yaml --params-file hardware.yaml
# The link and calibration values must agree on both ends; on the real rig only the
# hardware_plant section applies (target_address = the I/O box).
hardware_plant:
  ros__parameters:
    target_address: 127.0.0.1        # the I/O target (the emulator on loopback)
    target_port: 50101               # target's UDP port for command datagrams
    target_source_port: 50101        # the target's datagrams must come from this port (0 = any: activation refused)
    link_layout_version: 1           # 2 on a real rig: HMAC-SHA256 with link_key_file (docs/io_target_protocol.md)
    link_key_file: ''                # layout 2: the rig's key (ros2 run hb_plant make_link_key <path>)
    local_address: 0.0.0.0
    local_port: 50102                # host's UDP port for measurement datagrams
    link_timeout: 0.02               # s, silence = link lost -> safe voltages, deactivate
    command_timeout: 0.05            # s, stale valve command -> safe voltages
    max_sample_age_periods: 5.0      # a command answering an older sample is not forwarded (it would act late)
    voltage_min: 0.0                 # V
    voltage_max: 10.0                # V
    load_cell: true
    velocity_filter_corner: 2000.0   # rad/s
    publish_velocity: true           # false: empty velocity, for sfc_controller state_source: estimated
    displacement_gain: [1.0e-4, 1.0e-4]   # m per raw unit (10 V/mm sensors)
    displacement_offset: [0.0, 0.0]       # m
    pressure_gain: [5.0e+5, 5.0e+5, 5.0e+5, 5.0e+5]   # Pa per raw unit (0..10 V = 0..50 bar)
    pressure_offset: [0.0, 0.0, 0.0, 0.0]             # Pa
    load_gain: [100.0, 100.0]             # N per raw unit
    load_offset: [0.0, 0.0]               # N

rig_emulator:
  ros__parameters:
    host_address: 127.0.0.1
    host_port: 50102
    local_address: 127.0.0.1
    local_port: 50101
    command_timeout: 0.02            # s, the target's own watchdog
    link_layout_version: 1           # must match the hardware plant's
    link_key_file: ''
    load_cell: true
    duration: 0.0                    # s after ~/start (0: run until stopped)
    load_profile: step
    load_magnitude: 100.0            # N
    load_angle_deg: 35.0             # deg
    load_start: 0.1                  # s after ~/start
    load_duration: 0.5               # s
    fault: none                      # none | drop | delay | duplicate | corrupt | stop | stuck (settable at run time)
    displacement_gain: [1.0e-4, 1.0e-4]
    displacement_offset: [0.0, 0.0]
    pressure_gain: [5.0e+5, 5.0e+5, 5.0e+5, 5.0e+5]
    pressure_offset: [0.0, 0.0, 0.0, 0.0]
    load_gain: [100.0, 100.0]
    load_offset: [0.0, 0.0]
