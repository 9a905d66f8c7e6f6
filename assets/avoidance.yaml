# Potential-field collision avoidance (paper section VII, eq. (15) and Fig. 3).
# Distances d_o are those the estimators give and the env reports: from the nearest rotor hub to the
# surface below (ground), above (ceiling) or beside (wall), in m. The paper gives no values for
# r_o, s_o and beta_o; ours are chosen for cf134 (R = 0.0381 m) and stated in rotor radii.
attraction:
  gain: 0.8                 # 1/s: velocity toward the goal per metre of goal error
  max_speed: 0.15           # m/s: the attraction's speed cap (the paper's demonstrations fly slowly);
                            # pf-temporal's own cap is policies.pf-temporal.max_speed (0.10)
repulsion:
  # eq. (15): v_o = beta_o (r_o + s_o) for d_o < r_o; beta_o (r_o + s_o - d_o) up to r_o + s_o; else 0
  ground:  {r: 0.076, s: 0.114, beta: 1.5}   # 2R and 3R: repels within 5R, at most 0.29 m/s
  ceiling: {r: 0.057, s: 0.095, beta: 1.5}   # 1.5R and 2.5R: the in-ceiling effect is half as strong
  wall:    {r: 0.076, s: 0.114, beta: 1.5}   # 2R and 3R: the rotor tip is 1R closer than the hub
estimate_rate_hz: 12.5      # Hz, how often the estimates feeding the field refresh (paper: 12.5 Hz)
wall_side_lowpass_hz: 2.0   # Hz, eq. (13) filter on the side-pair difference that tells where the wall is
# command units: a filtered side-pair difference at or below this gives no wall direction (no push).
# Measured in IPEWallAvoid-v0 with the wall removed, its 95th percentile is 0.005; within 3.5R of
# the wall its 5th percentile is 0.006.
wall_side_threshold: 0.006
# which distances each task's field uses (the paper's Fig. 8(a)-(c) avoid one obstacle type each;
# the course of Fig. 8(d) estimates all three at once)
senses:
  ground: [ground]
  ceiling: [ceiling]
  wall: [wall]
  course: [ground, ceiling, wall]
  maze: [wall]
  procedural: [ground, ceiling, wall]
