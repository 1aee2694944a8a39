# The paper's step-load experiment (Figure 7): 100 N at 35 deg from t = 0.1 s for 0.5 s,
# simulated for 1 s in lockstep. Given after hb_bringup's rig.yaml, so it overrides it.
sim_plant:
  ros__parameters:
    timing_mode: lockstep
    duration: 1.0
    load_profile: step
    load_magnitude: 100.0
    load_angle_deg: 35.0
    load_start: 0.1
    load_duration: 0.5
