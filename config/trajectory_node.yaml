/**:
  ros__parameters:
    trajectory:
      kind: 'circle'  # reference: circle, spiral, lemniscate, hover (Table 3, a hover point and any from other packages); one of circle, spiral, lemniscate, hover; settable at runtime
      hover_x: 0.0  # hover point x [m]; range [-10000.0, 10000.0]; settable at runtime
      hover_y: 0.0  # hover point y [m]; range [-10000.0, 10000.0]; settable at runtime
      hover_z: 1.0  # hover point z [m]; range [0.0, 10000.0]; settable at runtime
      hover_yaw: 0.0  # hover yaw [rad]; range [-3.141592653589793, 3.141592653589793]; settable at runtime
      time_offset: 0.0  # reference time = sim time + this [s]; range [-10000.0, 10000.0]; settable at runtime
      takeoff_blend: 0.0  # smooth take-off: blend from rest at the origin into the reference over this long (quintic), at least 0.001 s; 0 = the paper (none) [s]; range [0.0, 1000.0]
    sim:
      physics_rate: 1000.0  # RK4 physics rate [Hz]; range [10.0, 20000.0]
      control_rate: 250.0  # control rate; must divide the physics rate [Hz]; range [1.0, 20000.0]
    graph:
      time_mode: 'realtime'  # realtime: physics paced by the wall clock (nodes run by hand); lockstep: the sim steps once the command for the current state arrives (quad_bringup and the studies set it); sim and controller must agree; one of lockstep, realtime
      realtime_priority: 0  # SCHED_FIFO priority (1-98) of every thread of the node, as real-time control loops run; 0: the default scheduler. Needs CAP_SYS_NICE or root: refused, the node warns once and runs on; range [0, 98]
      writer_history: 5.0  # realtime: how much of each stream its writer keeps for a reader that falls behind (the recorder): a publish never waits for a reader, and one further behind loses the oldest samples, which the bag counts (lockstep keeps all: the flight waits for its readers) [s]; range [0.01, 60.0]
    trajectory_node:
      lead: 0.04  # publish each reference this long before its sample time (at least one control period): a late or starved trajectory node still finds the controller covered [s (sim)]; range [0.0, 0.25]
      backlog: 0.1  # after a /clock gap (the node was busy or frozen), the references missed in the last this long are still published: the controller answers states up to controller_node.state_timeout old (older ones are never replayed) [s (sim)]; range [0.0, 1.0]
      poll_period: 0.002  # how often the newest /clock is read (one wake-up per period, not one per tick: 1000 ticks per second in realtime; every 0.02 s until the first tick); lead covers it [s (wall)]; range [0.0002, 0.02]
    viz:
      marker_rate: 20.0  # rate of /quad/markers in wall time (a viewer takes 10-30 Hz); 0: no markers [Hz (wall)]; range [0.0, 100.0]; settable at runtime
