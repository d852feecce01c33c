/**:
  ros__parameters:
    graph:
      time_mode: 'realtime'  # realtime: physics paced by the wall clock (nodes run by hand); lockstep: the sim steps once the command for the current state arrives (quad_bringup and the studies set it); sim and controller must agree; one of lockstep, realtime
      realtime_priority: 0  # SCHED_FIFO priority (1-98) of every thread of the node, as real-time control loops run; 0: the default scheduler. Needs CAP_SYS_NICE or root: refused, the node warns once and runs on; range [0, 98]
      writer_history: 5.0  # realtime: how much of each stream its writer keeps for a reader that falls behind (the recorder): a publish never waits for a reader, and one further behind loses the oldest samples, which the bag counts (lockstep keeps all: the flight waits for its readers) [s]; range [0.01, 60.0]
    sim_node:
      lockstep_timeout: 1.0  # lockstep: warn (once per stall) when the command for the current state is this late [s (wall)]; range [0.01, 3600.0]; settable at runtime
      lockstep_on_timeout: 'wait'  # lockstep, after the timeout: keep waiting, or hold the last command and step on; one of wait, hold; settable at runtime
      observer_gate: 10000  # lockstep: every this many samples, and before it exits, the sim waits until every reader acknowledged its streams (a lagging recorder holds the flight, never a writer in the middle of it) [samples]; range [1, 30000]
      command_timeout: 0.5  # no valid command for this long: motors to idle (0 rad/s) [s (sim)]; range [0.001, 3600.0]; settable at runtime
      wait_for_subscribers: 1  # start once /quad/odom has this many matched subscribers (2: a controller and a recorder); range [1, 100]
      wait_for_recorder: false  # also start only once mcap_recorder_node subscribes /quad/odom, /quad/control_inputs and /quad/disturbance
      wait_for_reference: true  # start only once /quad/reference has a publisher (besides a matched controller)
      path_rate: 10.0  # rate of /quad/path [Hz (sim)]; range [0.1, 100.0]
      path_length: 300  # poses kept in /quad/path (oldest dropped); range [1, 100000]
      on_finish: 'stay'  # at sim.duration: stay alive (stopped) or exit with code 0; one of stay, exit
      command_source: ''  # the node whose /quad/rotor_command the sim follows (one source at a time); empty: the first publisher
    sim:
      physics_rate: 1000.0  # RK4 physics rate [Hz]; range [10.0, 20000.0]
      control_rate: 250.0  # control rate; must divide the physics rate [Hz]; range [1.0, 20000.0]
      duration: 60.0  # flight duration in sim time [s]; range [0.0, 36000.0]
      motor_time_constant: 0.0  # first-order rotor lag; 0 = none [s]; range [0.0, 1.0]
      ground: true  # ground plane at z = 0 (the vehicle starts on it)
      initial_z: 0.0  # initial height (0 = resting on the ground) [m]; range [0.0, 10000.0]
      start: 'ground'  # ground: at rest at (0, 0, initial_z), rotors stopped (the paper); on_path: at the reference's initial state, hovering; one of ground, on_path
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
    disturbance:
      gain_a: 0.0  # A in fs1 = A x1 sin t (z channel) [1/s^2]; range [-100.0, 100.0]; settable at runtime
      gain_b: 0.0  # B in fs2 = B x1 cos t (roll channel) [1/s^2]; range [-100.0, 100.0]; settable at runtime
      gain_c: 0.0  # C in fs3 = C x5 cos 2t (pitch channel) [1/s^2]; range [-100.0, 100.0]; settable at runtime
      gain_d: 0.0  # D in fs4 = D x3 sin 2t (yaw channel) [1/s^2]; range [-100.0, 100.0]; settable at runtime
      wind_x: 0.0  # constant wind force along world x [N]; range [-100.0, 100.0]; settable at runtime
      wind_y: 0.0  # constant wind force along world y [N]; range [-100.0, 100.0]; settable at runtime
      wind_z: 0.0  # constant wind force along world z [N]; range [-100.0, 100.0]; settable at runtime
      gust_std: 0.0  # gust force standard deviation per axis [N]; range [0.0, 100.0]
      gust_time_constant: 1.0  # gust correlation time (Gauss-Markov) [s]; range [0.01, 100.0]
      payload_mass: 0.0  # mass added to the plant at payload_time [kg]; range [0.0, 50.0]
      payload_time: 20.0  # sim time of the payload step [s]; range [0.0, 36000.0]
      mass_mismatch: 0.0  # plant mass = nominal * (1 + this); range [-0.9, 5.0]
      inertia_mismatch: 0.0  # plant inertias = nominal * (1 + this); range [-0.9, 5.0]
      noise_position: 0.0  # std of noise on the measured position [m]; range [0.0, 10.0]
      noise_velocity: 0.0  # std of noise on the measured velocity [m/s]; range [0.0, 10.0]
      noise_angle: 0.0  # std of noise on the measured angles [rad]; range [0.0, 1.0]
      noise_rate: 0.0  # std of noise on the measured body rates [rad/s]; range [0.0, 10.0]
      seed: 0  # seed of the gust and noise generators; range [0, 2147483647]
    viz:
      marker_rate: 20.0  # rate of /quad/markers in wall time (a viewer takes 10-30 Hz); 0: no markers [Hz (wall)]; range [0.0, 100.0]; settable at runtime
    trajectory:
      kind: 'circle'  # reference: circle, spiral, lemniscate, hover (Table 3, a hover point and any from other packages); one of circle, spiral, lemniscate, hover
      hover_x: 0.0  # hover point x [m]; range [-10000.0, 10000.0]
      hover_y: 0.0  # hover point y [m]; range [-10000.0, 10000.0]
      hover_z: 1.0  # hover point z [m]; range [0.0, 10000.0]
      hover_yaw: 0.0  # hover yaw [rad]; range [-3.141592653589793, 3.141592653589793]
      time_offset: 0.0  # reference time = sim time + this [s]; range [-10000.0, 10000.0]
      takeoff_blend: 0.0  # smooth take-off: blend from rest at the origin into the reference over this long (quintic), at least 0.001 s; 0 = the paper (none) [s]; range [0.0, 1000.0]
