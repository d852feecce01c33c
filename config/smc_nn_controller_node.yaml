/**:
  ros__parameters:
    graph:
      time_mode: 'realtime'  # realtime: physics paced by the wall clock (nodes run by hand); lockstep: the sim steps once the command for the current state arrives (quad_bringup and the studies set it); sim and controller must agree; one of lockstep, realtime
      realtime_priority: 0  # SCHED_FIFO priority (1-98) of every thread of the node, as real-time control loops run; 0: the default scheduler. Needs CAP_SYS_NICE or root: refused, the node warns once and runs on; range [0, 98]
      writer_history: 5.0  # realtime: how much of each stream its writer keeps for a reader that falls behind (the recorder): a publish never waits for a reader, and one further behind loses the oldest samples, which the bag counts (lockstep keeps all: the flight waits for its readers) [s]; range [0.01, 60.0]
    controller_node:
      reference_timeout: 0.1  # realtime: a reference older than this than the state is stale (hold position) [s (sim)]; range [0.0, 3600.0]; settable at runtime
      reference_wait: 2.0  # lockstep: wait this long for the reference of the state, then hold position [s (wall)]; range [0.01, 3600.0]; settable at runtime
      state_timeout: 0.1  # a state older than this (against /clock; realtime, for 0.1 s after a stall, against the later of it and the /clock before the stall plus the wall time since) is stale: no command, and say so [s (sim)]; range [0.0, 3600.0]; settable at runtime
      reference_source: ''  # the node whose /quad/reference the controller follows (one source at a time); empty: the first publisher
    sim:
      physics_rate: 1000.0  # RK4 physics rate [Hz]; range [10.0, 20000.0]
      control_rate: 250.0  # control rate; must divide the physics rate [Hz]; range [1.0, 20000.0]
    vehicle:
      preset: 'paper'  # the airframe whose values (vehicle group, rotor lag, shipped smc gains) are the defaults; values given override them: paper (the paper's vehicle (Table 1; SPEC 5): 2 kg, 0.45 m arms), crazyflie (Bitcraze Crazyflie 2.x: 30 g, 43 mm arms), hummingbird (AscTec Hummingbird (as in RotorS): 0.5 kg, 0.17 m arms); one of paper, crazyflie, hummingbird
      mass: 2.0  # vehicle mass m [kg]; range [0.01, 100.0]
      arm_length: 0.45  # arm length d [m]; range [0.01, 5.0]
      thrust_coefficient: 7.73e-06  # rotor lift coefficient Kp = b [N s^2]; range [1e-09, 0.01]
      drag_coefficient: 1.275e-07  # rotor drag coefficient Kd [N m s^2]; range [1e-11, 0.001]
      ixx: 0.0119  # inertia Ix [kg m^2]; range [1e-05, 10.0]
      iyy: 0.0119  # inertia Iy [kg m^2]; range [1e-05, 10.0]
      izz: 0.0223  # inertia Iz [kg m^2]; range [1e-05, 10.0]
      kfax: 0.0005567  # aerodynamic friction about x [N s/rad]; range [0.0, 1.0]
      kfay: 0.0005567  # aerodynamic friction about y [N s/rad]; range [0.0, 1.0]
      kfaz: 0.0006354  # aerodynamic friction about z [N s/rad]; range [0.0, 1.0]
      kftx: 0.0005567  # translational drag along x [N s/m]; range [0.0, 10.0]
      kfty: 0.0005567  # translational drag along y [N s/m]; range [0.0, 10.0]
      kftz: 0.0006354  # translational drag along z [N s/m]; range [0.0, 10.0]
      rotor_inertia: 0.00085  # rotor inertia Jr [kg m^2]; range [0.0, 1.0]
      gravity: 9.81  # gravitational acceleration g [m/s^2]; range [1.0, 30.0]
      thrust_to_weight: 2.0  # maximum thrust over weight; sets w_max; range [1.05, 20.0]
    controller:
      kind: 'smc_nn'  # controller: smc (sign, frozen gains), smc_nn (tanh, adaptive gains), pid (cascaded PID baseline), ismc_adaptive (beyond the paper: integral SMC, boundary layer, adaptive disturbance estimates and gains that do not wind up); one of smc, smc_nn, pid, ismc_adaptive
      tilt_limit: 35.0  # limit of the desired roll and pitch [deg]; range [1.0, 89.0]; settable at runtime
      thrust_floor: 0.1  # U1 floor before it divides Ux, Uy, in m g; range [0.01, 1.0]; settable at runtime
      filter_omega: 20.0  # desired-angle filter natural frequency [rad/s]; range [0.1, 1000.0]
      filter_zeta: 1.0  # desired-angle filter damping; range [0.1, 10.0]
      mixer: 'clip'  # mixer: clip (each rotor to [0, w_max], the paper) or attitude_priority (keep the moments, give up collective thrust first); one of clip, attitude_priority; settable at runtime
    smc:
      adaptation: 'per_sample'  # SMC-NN law: per control sample or continuous; one of per_sample, continuous
      eps_z: 1.0  # initial switching gain eps1 (altitude); range [0.0, 1000.0]; settable at runtime
      eps_phi: 2.0  # initial switching gain eps2 (roll); range [0.0, 1000.0]; settable at runtime
      eps_theta: 2.0  # initial switching gain eps3 (pitch); range [0.0, 1000.0]; settable at runtime
      eps_psi: 2.0  # initial switching gain eps4 (yaw); range [0.0, 1000.0]; settable at runtime
      w_z: 40.0  # initial surface slope w1 (altitude) [1/s]; range [0.0, 10000.0]; settable at runtime
      w_phi: 10.0  # initial surface slope w2 (roll) [1/s]; range [0.0, 10000.0]; settable at runtime
      w_theta: 10.0  # initial surface slope w3 (pitch) [1/s]; range [0.0, 10000.0]; settable at runtime
      w_psi: 15.0  # initial surface slope w4 (yaw) [1/s]; range [0.0, 10000.0]; settable at runtime
      eta_z: 0.01  # learning rate eta1 (altitude); range [0.0, 10.0]; settable at runtime
      eta_phi: 0.01  # learning rate eta2 (roll); range [0.0, 10.0]; settable at runtime
      eta_theta: 0.01  # learning rate eta3 (pitch); range [0.0, 10.0]; settable at runtime
      eta_psi: 0.01  # learning rate eta4 (yaw); range [0.0, 10.0]; settable at runtime
      eps_min: 0.1  # lower projection bound of every eps; range [0.0, 1000.0]; settable at runtime
      eps_max: 50.0  # upper projection bound of every eps; range [0.0, 10000.0]; settable at runtime
      w_min: 0.5  # lower projection bound of every w [1/s]; range [0.0, 10000.0]; settable at runtime
      w_max: 200.0  # upper projection bound of every w [1/s]; range [0.0, 100000.0]; settable at runtime
      k1: 10.0  # roll surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k2: 10.0  # pitch surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k3: 10.0  # yaw surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k4: 2.0  # x surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k5: 2.0  # y surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k6: 5.0  # altitude surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      alpha_x: 1.0  # x surface slope alpha7 [1/s]; range [0.0, 1000.0]; settable at runtime
      alpha_y: 1.0  # y surface slope alpha9 [1/s]; range [0.0, 1000.0]; settable at runtime
      eps_position: 1.0  # x and y switching gain [m/s^2]; range [0.0, 1000.0]; settable at runtime
    pid:
      position_kp: 10.0  # position proportional gain [1/s^2]; range [0.0, 1000.0]; settable at runtime
      position_ki: 2.0  # position integral gain [1/s^3]; range [0.0, 1000.0]; settable at runtime
      position_kd: 6.0  # position derivative gain [1/s]; range [0.0, 1000.0]; settable at runtime
      attitude_kp: 400.0  # attitude and yaw proportional gain [1/s^2]; range [0.0, 100000.0]; settable at runtime
      attitude_kd: 40.0  # attitude and yaw derivative gain [1/s]; range [0.0, 10000.0]; settable at runtime
      integral_limit: 2.0  # position integrator clamp [m s]; range [0.0, 1000.0]; settable at runtime
    ismc:
      lambda_z: 3.0  # altitude surface slope [1/s]; range [0.0, 1000.0]; settable at runtime
      lambda_xy: 3.0  # x, y surface slope [1/s]; range [0.0, 1000.0]; settable at runtime
      lambda_attitude: 3.0  # roll, pitch surface slope [1/s]; range [0.0, 10000.0]; settable at runtime
      lambda_yaw: 8.0  # yaw surface slope [1/s]; range [0.0, 10000.0]; settable at runtime
      k_z: 4.0  # altitude surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k_xy: 4.0  # x, y surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k_attitude: 70.0  # roll, pitch surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      k_yaw: 8.0  # yaw surface gain [1/s]; range [0.0, 10000.0]; settable at runtime
      eps_z: 0.5  # initial altitude switching gain [m/s^2]; range [0.0, 1000.0]; settable at runtime
      eps_xy: 0.5  # initial x, y switching gain [m/s^2]; range [0.0, 1000.0]; settable at runtime
      eps_attitude: 2.0  # initial roll, pitch switching gain [1/s^2]; range [0.0, 10000.0]; settable at runtime
      eps_yaw: 1.0  # initial yaw switching gain [1/s^2]; range [0.0, 10000.0]; settable at runtime
      boundary_z: 0.2  # altitude boundary layer Phi [m/s]; range [1e-06, 1000.0]; settable at runtime
      boundary_xy: 0.2  # x, y boundary layer Phi [m/s]; range [1e-06, 1000.0]; settable at runtime
      boundary_attitude: 0.5  # roll, pitch boundary layer Phi [rad/s]; range [1e-06, 1000.0]; settable at runtime
      boundary_yaw: 0.5  # yaw boundary layer Phi [rad/s]; range [1e-06, 1000.0]; settable at runtime
      gamma_eps: 0.5  # switching-gain rate, per eps0 and per boundary layer of |s| outside it [1/s]; range [0.0, 1000.0]; settable at runtime
      leakage_eps: 0.1  # switching-gain leakage to eps0 (sigma-modification) [1/s]; range [0.0, 1000.0]; settable at runtime
      eps_ratio_max: 4.0  # switching gains stay in [eps0, this eps0]; range [1.0, 1000.0]; settable at runtime
      gamma_z: 30.0  # altitude disturbance-estimate rate [1/s^2]; range [0.0, 10000.0]; settable at runtime
      gamma_xy: 30.0  # x, y disturbance-estimate rate [1/s^2]; range [0.0, 10000.0]; settable at runtime
      leakage_estimate: 0.0  # disturbance-estimate leakage [1/s]; range [0.0, 1000.0]; settable at runtime
      estimate_max: 5.0  # disturbance-estimate bound (projection) [m/s^2]; range [0.0, 1000.0]; settable at runtime
      error_limit_z: 1.0  # altitude error limit of the surface (climb rate lambda_z times this) [m]; range [0.001, 10000.0]; settable at runtime
      thrust_filter: 0.03  # time constant of the low-pass on the altitude feedback; 0 = none [s]; range [0.0, 10.0]; settable at runtime
      error_limit_xy: 1.0  # x, y error limit of the surface [m]; range [0.001, 10000.0]; settable at runtime
